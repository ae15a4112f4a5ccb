"""Binary keyframe packet: what the edge uploads and the cloud decodes (paper section 4.1).

Layout, version 2, all integers and floats little-endian:

Prelude, 24 bytes, never compressed::

    offset size  field
    0      4     magic b"SKFP"
    4      2     version (uint16) = 2 (1 is still read)
    6      2     flags (uint16): bits 0-3 codec (0 none, 1 zlib, 2 zstd, 3 lz4),
                                 bits 4-7 depth encoding (0 float32 metres, 1 uint16 millimetres),
                                 bits 8-15 reserved, must be 0
    8      4     header_len (uint32) = 224 for version 2, 208 for version 1
    12     4     payload_len (uint32): bytes of the (compressed) payload after the header
    16     4     raw_payload_len (uint32): bytes of the payload once decompressed
    20     4     crc32 (uint32, zlib.crc32) of header + payload as stored

Header, 224 bytes, never compressed (`HEADER_STRUCT`)::

    agent_id, seq, segment, n_keypoints, image_height, image_width,
    intrinsics_width, intrinsics_height                      8 x uint32
    timestamp_s (image acquisition time)                     float64
    fx, fy, cx, cy, depth_factor                             5 x float64
    pose_world_cam, row-major 4x4                            16 x float64
    camera model: camera_type (0 RGB-D, 1 rectified stereo),
                  image_channels (3 colour, 1 grey)          2 x uint32
                  baseline_m (stereo > 0; RGB-D 0)           float64

Version 1 has the header without the camera model (208 bytes): an RGB-D camera with colour images.

Payload (compressed as a whole by the codec)::

    image        image_height * image_width * image_channels   uint8 (the left image of a stereo pair)
    depth        image_height * image_width       float32 [m] or uint16 [mm] (0 = no reading; a stereo
                                                  keyframe's depth is measured from its pair on the edge)
    keypoints_uv n_keypoints * 2                  float32 [px]
    descriptors  n_keypoints * 32                 uint8 (ORB)

At 640x480 with float32 depth the raw packet is 24 + 224 + 921,600 + 1,228,800 + 40·N bytes (about
2.19 MB with N = 1000 features); a 752x480 grey stereo keyframe is 24 + 224 + 360,960 + 1,443,840 +
40·N. `decode_keyframe` rejects, with a `PacketError` naming the problem,
packets that are truncated or have trailing bytes, a wrong magic, an unknown version (above 2), flags or
header length, a camera model that is not one (type, channels, a baseline that does not fit the type), a
CRC mismatch, a declared size above `max_decoded_bytes`, a payload size that disagrees with the header,
a payload that does not decompress to exactly the declared size, data after the compressed stream (for
every codec: a second frame, garbage or padding), and header values a CRC does not vouch for: NaN or
infinite timestamps, intrinsics or pose entries, intrinsics of another image size, a pose that is not
rigid. Input that is not bytes is a PacketError too. Decompression is bounded (it never produces more
than raw_payload_len + 1 bytes), so a decompression bomb is refused without being expanded.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass
from typing import cast

import lz4.frame
import numpy as np
import zstandard
from isal import isal_zlib

from simulator.camera import CameraIntrinsics, CameraType
from simulator.errors import PacketError
from simulator.slam.frontend_config import Codec, DepthEncoding
from simulator.slam.keyframe import Keyframe

MAGIC = b"SKFP"
VERSION = 2  # what the encoder writes
PRELUDE_STRUCT = struct.Struct("<4sHHIIII")
HEADER_STRUCT_V1 = struct.Struct("<8Id5d16d")
HEADER_STRUCT = struct.Struct("<8Id5d16dIId")  # version 2: + camera_type, image_channels, baseline_m
PRELUDE_LEN = PRELUDE_STRUCT.size  # 24
HEADER_LEN = HEADER_STRUCT.size  # 224
HEADER_LENS = {1: HEADER_STRUCT_V1.size, 2: HEADER_LEN}  # every version the decoder reads
DEFAULT_MAX_DECODED_BYTES = 64 * 1024 * 1024
MAX_IMAGE_SIDE = 16384
MAX_KEYPOINTS = 1_000_000
POSE_TOLERANCE = 1e-6  # of R R^T - I and of the last row (real poses are within 1e-12)

CODEC_IDS = {Codec.NONE: 0, Codec.ZLIB: 1, Codec.ZSTD: 2, Codec.LZ4: 3}
CODEC_BY_ID = {v: k for k, v in CODEC_IDS.items()}
DEPTH_IDS = {DepthEncoding.FLOAT32_M: 0, DepthEncoding.UINT16_MM: 1}
DEPTH_BY_ID = {v: k for k, v in DEPTH_IDS.items()}
DEPTH_BYTES = {DepthEncoding.FLOAT32_M: 4, DepthEncoding.UINT16_MM: 2}
CAMERA_IDS = {CameraType.RGBD: 0, CameraType.STEREO: 1}
CAMERA_BY_ID = {v: k for k, v in CAMERA_IDS.items()}
IMAGE_CHANNELS = (1, 3)
MAX_BASELINE_M = 1000.0


@dataclass(frozen=True)
class PacketInfo:
    version: int
    codec: Codec
    depth_encoding: DepthEncoding
    raw_size: int  # prelude + header + uncompressed payload [bytes]
    compressed_size: int  # bytes on the wire

    @property
    def ratio(self) -> float:
        return self.compressed_size / self.raw_size if self.raw_size else 1.0


def payload_size(
    height: int, width: int, n_keypoints: int, depth_encoding: DepthEncoding | str, channels: int = 3
) -> int:
    depth_bytes = DEPTH_BYTES[DepthEncoding(depth_encoding)]
    return height * width * (channels + depth_bytes) + n_keypoints * (2 * 4 + 32)


def _channels(image: np.ndarray) -> int:
    return 1 if image.ndim == 2 else int(image.shape[2])


def raw_size(kf: Keyframe, depth_encoding: DepthEncoding | str = DepthEncoding.FLOAT32_M) -> int:
    """Uncompressed packet size of a keyframe [bytes]."""
    h, w = kf.rgb.shape[:2]
    return PRELUDE_LEN + HEADER_LEN + payload_size(h, w, len(kf.keypoints_uv), depth_encoding, _channels(kf.rgb))


def _check_keyframe(kf: Keyframe) -> tuple[int, int, int]:
    if not (kf.rgb.ndim == 2 or (kf.rgb.ndim == 3 and kf.rgb.shape[2] == 3)) or kf.rgb.dtype != np.uint8:
        raise ValueError(f"keyframe image must be (H, W, 3) or (H, W) uint8, got {kf.rgb.shape} {kf.rgb.dtype}")
    h, w = kf.rgb.shape[:2]
    if kf.depth_m.shape != (h, w):
        raise ValueError(f"keyframe depth shape {kf.depth_m.shape} != rgb shape {(h, w)}")
    n = len(kf.keypoints_uv)
    if kf.keypoints_uv.shape != (n, 2) or kf.descriptors.shape != (n, 32):
        raise ValueError(f"keypoints {kf.keypoints_uv.shape} and descriptors {kf.descriptors.shape} disagree")
    if np.asarray(kf.pose_world_cam).shape != (4, 4):
        raise ValueError(f"pose must be 4x4, got {np.asarray(kf.pose_world_cam).shape}")
    _check_camera_model(CameraType(kf.camera_type), kf.baseline_m, ValueError)
    return h, w, n


def _check_camera_model(camera_type: CameraType, baseline_m: float, error: type[Exception]) -> None:
    if camera_type is CameraType.STEREO and not 0 < baseline_m <= MAX_BASELINE_M:
        raise error(f"a stereo camera's baseline must be in (0, {MAX_BASELINE_M:g}] m, got {baseline_m}")
    if camera_type is CameraType.RGBD and baseline_m != 0:
        raise error(f"an RGB-D camera has no baseline, got baseline_m {baseline_m}")


def _compress(raw: bytes, codec: Codec, level: int) -> bytes:
    if codec is Codec.NONE:
        return raw
    if codec is Codec.ZLIB:
        return zlib.compress(raw, level)
    if codec is Codec.ZSTD:
        return zstandard.ZstdCompressor(level=level).compress(raw)
    return bytes(lz4.frame.compress(raw, compression_level=level))


_ISAL_ERROR = cast(type[Exception], isal_zlib.error)  # a class (isal's stub declares an instance)


def _decompress(payload: bytes, codec: Codec, raw_len: int) -> bytes:
    """Decompress at most raw_len + 1 bytes; anything but exactly raw_len is an error."""
    try:
        if codec is Codec.NONE:
            out = payload
            complete = True
        elif codec is Codec.ZLIB:
            # ISA-L's inflate: a DEFLATE stream has one decoding, so the bytes are zlib's, 2.7x faster
            d = isal_zlib.decompressobj()
            out = d.decompress(payload, raw_len + 1)
            complete = d.eof and not d.unused_data
        elif codec is Codec.ZSTD:
            declared = zstandard.get_frame_parameters(payload).content_size
            if declared != zstandard.CONTENTSIZE_UNKNOWN and declared > raw_len:
                raise PacketError(f"zstd frame declares {declared} bytes, beyond the header's {raw_len} "
                                  "(decompression bomb?)")
            if declared != zstandard.CONTENTSIZE_UNKNOWN and declared < raw_len:
                raise PacketError(f"zstd frame declares {declared} bytes, header declares {raw_len} (truncated stream)")
            # one frame, exactly: a second frame, garbage or padding after it is an error
            out = zstandard.ZstdDecompressor().decompress(payload, max_output_size=raw_len, allow_extra_data=False)
            complete = True
        else:
            d4 = lz4.frame.LZ4FrameDecompressor()
            out = d4.decompress(payload, max_length=raw_len + 1)
            complete = bool(d4.eof) and not d4.unused_data
    except (zlib.error, _ISAL_ERROR, zstandard.ZstdError, RuntimeError) as exc:
        raise PacketError(f"corrupt {codec.value} payload: {exc}") from exc
    if len(out) > raw_len:
        raise PacketError(f"payload decompresses beyond the declared {raw_len} bytes (decompression bomb?)")
    if len(out) < raw_len or not complete:
        raise PacketError(f"payload decompresses to {len(out)} bytes, header declares {raw_len} (truncated stream)")
    return out


def encode_keyframe(
    kf: Keyframe,
    codec: Codec | str = Codec.ZLIB,
    level: int = 6,
    depth_encoding: DepthEncoding | str = DepthEncoding.FLOAT32_M,
) -> bytes:
    """Serialize (and compress) a keyframe into one packet (layout in the module docstring)."""
    codec = Codec(codec)
    depth_encoding = DepthEncoding(depth_encoding)
    h, w, n = _check_keyframe(kf)
    intr = kf.intrinsics
    header = HEADER_STRUCT.pack(
        kf.agent_id, kf.seq, kf.segment, n, h, w, intr.width, intr.height,
        float(kf.timestamp_s), intr.fx, intr.fy, intr.cx, intr.cy, intr.depth_factor,
        *np.asarray(kf.pose_world_cam, dtype="<f8").reshape(16).tolist(),
        CAMERA_IDS[CameraType(kf.camera_type)], _channels(kf.rgb), float(kf.baseline_m),
    )
    if depth_encoding is DepthEncoding.FLOAT32_M:
        depth = np.ascontiguousarray(kf.depth_m, dtype="<f4")
    else:
        depth_mm = np.rint(np.nan_to_num(kf.depth_m, nan=0.0, posinf=0.0, neginf=0.0) * 1000.0)
        depth = np.clip(depth_mm, 0, 65535).astype("<u2")
    raw = b"".join(
        [
            np.ascontiguousarray(kf.rgb, dtype=np.uint8).tobytes(),
            depth.tobytes(),
            np.ascontiguousarray(kf.keypoints_uv, dtype="<f4").tobytes(),
            np.ascontiguousarray(kf.descriptors, dtype=np.uint8).tobytes(),
        ]
    )
    payload = _compress(raw, codec, level)
    flags = CODEC_IDS[codec] | (DEPTH_IDS[depth_encoding] << 4)
    crc = zlib.crc32(payload, zlib.crc32(header))
    prelude = PRELUDE_STRUCT.pack(MAGIC, VERSION, flags, HEADER_LEN, len(payload), len(raw), crc)
    return prelude + header + payload


def _parse_prelude(data: bytes) -> tuple[int, Codec, DepthEncoding, int, int, int]:
    if len(data) < PRELUDE_LEN:
        raise PacketError(f"truncated packet: {len(data)} bytes, shorter than the {PRELUDE_LEN}-byte prelude")
    magic, version, flags, header_len, payload_len, raw_len, crc = PRELUDE_STRUCT.unpack_from(data, 0)
    if magic != MAGIC:
        raise PacketError(f"bad magic {magic!r}, expected {MAGIC!r} (not a keyframe packet)")
    if version not in HEADER_LENS:
        raise PacketError(f"unsupported packet version {version} (this decoder reads versions 1 to {VERSION})")
    codec_id, depth_id, reserved = flags & 0xF, (flags >> 4) & 0xF, flags >> 8
    if codec_id not in CODEC_BY_ID or depth_id not in DEPTH_BY_ID or reserved:
        raise PacketError(f"unknown flags 0x{flags:04x} (codec {codec_id}, depth encoding {depth_id})")
    if header_len != HEADER_LENS[version]:
        raise PacketError(f"bad header length {header_len}, expected {HEADER_LENS[version]} for version {version}")
    return version, CODEC_BY_ID[codec_id], DEPTH_BY_ID[depth_id], payload_len, raw_len, crc


def with_agent_id(data: bytes, agent_id: int) -> bytes:
    """The same packet as agent `agent_id` sent it (header field and CRC rewritten, payload untouched)."""
    _parse_prelude(data)
    fields = list(HEADER_STRUCT.unpack_from(data, PRELUDE_LEN))
    if fields[0] == agent_id:
        return data
    fields[0] = agent_id
    header = HEADER_STRUCT.pack(*fields)
    payload = memoryview(data)[PRELUDE_LEN + HEADER_LEN :]
    magic, version, flags, header_len, payload_len, raw_len, _ = PRELUDE_STRUCT.unpack_from(data, 0)
    crc = zlib.crc32(payload, zlib.crc32(header))
    return PRELUDE_STRUCT.pack(magic, version, flags, header_len, payload_len, raw_len, crc) + header + bytes(payload)


def packet_info(data: bytes) -> PacketInfo:
    """Codec, depth encoding, raw and compressed size from a packet's prelude (no decoding)."""
    version, codec, depth_encoding, _, raw_len, _ = _parse_prelude(data)
    return PacketInfo(version, codec, depth_encoding, PRELUDE_LEN + HEADER_LENS[version] + raw_len, len(data))


def _check_header_values(h: int, w: int, iw: int, ih: int, floats: tuple[float, ...], pose: np.ndarray) -> None:
    """Values a valid CRC does not vouch for: finite numbers, intrinsics of this image, a rigid pose."""
    t, fx, fy, _cx, _cy, depth_factor = floats
    if not all(np.isfinite(floats)) or not np.isfinite(pose).all():
        raise PacketError(f"header holds a non-finite value (timestamp {t}, intrinsics {floats[1:]}, or the pose)")
    if (iw, ih) != (w, h):
        raise PacketError(f"intrinsics are for a {iw}x{ih} image, the packet carries {w}x{h}")
    if not (fx > 0 and fy > 0 and depth_factor > 0):
        raise PacketError(f"implausible intrinsics: fx {fx}, fy {fy}, depth_factor {depth_factor} (must be > 0)")
    rotation = pose[:3, :3]
    if (
        np.abs(pose[3] - (0.0, 0.0, 0.0, 1.0)).max() > POSE_TOLERANCE
        or np.abs(rotation).max() > 1.0 + POSE_TOLERANCE  # (a rotation's entries are within [-1, 1])
        or np.abs(rotation @ rotation.T - np.eye(3)).max() > POSE_TOLERANCE
    ):
        raise PacketError("the pose is not a rigid transform (rotation not orthonormal or last row not 0 0 0 1)")


def decode_keyframe(data: bytes, max_decoded_bytes: int = DEFAULT_MAX_DECODED_BYTES) -> Keyframe:
    """Parse, verify and decompress one packet; raises PacketError on any defect (see module docstring)."""
    if not isinstance(data, bytes | bytearray | memoryview):
        raise PacketError(f"a packet must be bytes, got {type(data).__name__}")
    data = bytes(data)
    version, codec, depth_encoding, payload_len, raw_len, crc = _parse_prelude(data)
    header_len = HEADER_LENS[version]
    expected = PRELUDE_LEN + header_len + payload_len
    if len(data) < expected:
        raise PacketError(f"truncated packet: {len(data)} bytes, header declares {expected}")
    if len(data) > expected:
        raise PacketError(f"{len(data) - expected} trailing bytes after the declared {expected}-byte packet")
    if raw_len > max_decoded_bytes:
        raise PacketError(f"oversized packet: declares {raw_len} decoded bytes, limit is {max_decoded_bytes}")
    header = data[PRELUDE_LEN : PRELUDE_LEN + header_len]
    payload = data[PRELUDE_LEN + header_len :]
    actual_crc = zlib.crc32(payload, zlib.crc32(header))
    if actual_crc != crc:
        raise PacketError(f"CRC mismatch: stored 0x{crc:08x}, computed 0x{actual_crc:08x} (corrupted packet)")
    fields = (HEADER_STRUCT if version == 2 else HEADER_STRUCT_V1).unpack(header)
    agent_id, seq, segment, n, h, w, iw, ih = fields[:8]
    t, fx, fy, cx, cy, depth_factor = fields[8:14]
    pose = np.array(fields[14:30], dtype=np.float64).reshape(4, 4)
    camera_id, channels, baseline_m = fields[30:] if version == 2 else (CAMERA_IDS[CameraType.RGBD], 3, 0.0)
    if not (0 < h <= MAX_IMAGE_SIDE and 0 < w <= MAX_IMAGE_SIDE) or n > MAX_KEYPOINTS:
        raise PacketError(f"implausible header: image {h}x{w}, {n} keypoints")
    _check_header_values(h, w, iw, ih, (t, fx, fy, cx, cy, depth_factor), pose)
    if camera_id not in CAMERA_BY_ID or channels not in IMAGE_CHANNELS or not np.isfinite(baseline_m):
        raise PacketError(f"unknown camera model: type {camera_id}, {channels} image channels, baseline {baseline_m}")
    camera_type = CAMERA_BY_ID[camera_id]
    _check_camera_model(camera_type, baseline_m, PacketError)
    want = payload_size(h, w, n, depth_encoding, channels)
    if raw_len != want:
        raise PacketError(f"payload size {raw_len} does not match the header ({h}x{w} image, {n} keypoints: {want})")
    if codec is Codec.NONE and payload_len != raw_len:
        raise PacketError(f"uncompressed payload is {payload_len} bytes, header declares {raw_len}")
    raw = _decompress(payload, codec, raw_len)
    buf = np.frombuffer(raw, dtype=np.uint8)
    o = 0
    image = buf[o : o + h * w * channels].reshape((h, w) if channels == 1 else (h, w, channels)).copy()
    o += h * w * channels
    if depth_encoding is DepthEncoding.FLOAT32_M:
        depth = np.frombuffer(raw, dtype="<f4", count=h * w, offset=o).reshape(h, w).astype(np.float32)
        o += h * w * 4
    else:
        mm = np.frombuffer(raw, dtype="<u2", count=h * w, offset=o).reshape(h, w)
        depth = mm.astype(np.float32) / np.float32(1000.0)
        o += h * w * 2
    uv = np.frombuffer(raw, dtype="<f4", count=2 * n, offset=o).reshape(n, 2).astype(np.float32)
    o += 8 * n
    desc = buf[o : o + 32 * n].reshape(n, 32).copy()
    intr = CameraIntrinsics(fx, fy, cx, cy, iw, ih, depth_factor)
    return Keyframe(agent_id, seq, t, intr, pose, image, depth, uv, desc, segment, camera_type, baseline_m)
