"""Keyframe packet: round trips, sizes, and every rejection branch of the decoder."""

import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from simulator.camera import TUM_FR1, CameraIntrinsics, CameraType
from simulator.errors import PacketError
from simulator.slam.keyframe import Keyframe
from simulator.slam.packet import (
    HEADER_LEN,
    PRELUDE_LEN,
    PRELUDE_STRUCT,
    VERSION,
    decode_keyframe,
    encode_keyframe,
    packet_info,
    raw_size,
)

CODECS = ["zlib", "zstd", "lz4", "none"]
LEVELS = {"zlib": 6, "zstd": 3, "lz4": 0, "none": 0}


def make_keyframe(h: int = 48, w: int = 64, n: int = 20, seed: int = 0) -> Keyframe:
    rng = np.random.default_rng(seed)
    pose = np.eye(4)
    pose[:3, 3] = rng.normal(size=3)
    depth = rng.uniform(0.0, 5.0, size=(h, w)).astype(np.float32)
    depth[rng.random((h, w)) < 0.1] = 0.0
    return Keyframe(
        agent_id=3,
        seq=17,
        timestamp_s=1305031229.528748,
        intrinsics=CameraIntrinsics(100.0, 101.0, w / 2, h / 2, w, h),
        pose_world_cam=pose,
        rgb=rng.integers(0, 256, size=(h, w, 3), dtype=np.uint8),
        depth_m=depth,
        keypoints_uv=rng.uniform(0, w, size=(n, 2)).astype(np.float32),
        descriptors=rng.integers(0, 256, size=(n, 32), dtype=np.uint8),
        segment=2,
    )


def assert_same(a: Keyframe, b: Keyframe, depth_atol: float = 0.0) -> None:
    assert (a.agent_id, a.seq, a.segment, a.timestamp_s) == (b.agent_id, b.seq, b.segment, b.timestamp_s)
    assert a.intrinsics == b.intrinsics
    np.testing.assert_array_equal(a.pose_world_cam, b.pose_world_cam)
    np.testing.assert_array_equal(a.rgb, b.rgb)
    np.testing.assert_allclose(a.depth_m, b.depth_m, atol=depth_atol, rtol=0)
    assert b.depth_m.dtype == np.float32 and b.keypoints_uv.dtype == np.float32 and b.descriptors.dtype == np.uint8
    np.testing.assert_array_equal(a.keypoints_uv, b.keypoints_uv)
    np.testing.assert_array_equal(a.descriptors, b.descriptors)


@pytest.mark.parametrize("codec", CODECS)
def test_round_trip_float32_is_exact(codec):
    kf = make_keyframe()
    data = encode_keyframe(kf, codec=codec, level=LEVELS[codec])
    assert_same(kf, decode_keyframe(data))
    info = packet_info(data)
    assert info.codec.value == codec and info.raw_size == raw_size(kf) and info.compressed_size == len(data)


def test_round_trip_uint16_mm_within_half_a_millimetre():
    kf = make_keyframe()
    back = decode_keyframe(encode_keyframe(kf, depth_encoding="uint16_mm"))
    assert_same(kf, back, depth_atol=0.0005 + 1e-6)
    assert np.all(back.depth_m[kf.depth_m == 0] == 0)


@settings(max_examples=25, deadline=None)
@given(
    h=st.integers(1, 24),
    w=st.integers(1, 24),
    n=st.integers(0, 30),
    seed=st.integers(0, 2**31),
    codec=st.sampled_from(CODECS),
    depth_encoding=st.sampled_from(["float32_m", "uint16_mm"]),
)
def test_round_trip_property(h, w, n, seed, codec, depth_encoding):
    kf = make_keyframe(h, w, n, seed)
    data = encode_keyframe(kf, codec=codec, level=LEVELS[codec], depth_encoding=depth_encoding)
    assert_same(kf, decode_keyframe(data), depth_atol=0.0 if depth_encoding == "float32_m" else 0.0005 + 1e-6)


@settings(max_examples=30, deadline=None)
@given(cut=st.integers(0, 10_000), seed=st.integers(0, 2**31))
def test_any_truncation_is_rejected(cut, seed):
    data = encode_keyframe(make_keyframe(seed=seed % 100))
    with pytest.raises(PacketError):
        decode_keyframe(data[: cut % len(data)])


@settings(max_examples=30, deadline=None)
@given(pos=st.integers(0, 10**9), bit=st.integers(0, 7))
def test_any_single_bit_flip_is_rejected(pos, bit):
    data = bytearray(encode_keyframe(make_keyframe()))
    data[pos % len(data)] ^= 1 << bit
    with pytest.raises(PacketError):
        decode_keyframe(bytes(data))


def test_paper_like_raw_size_at_640x480():
    kf = make_keyframe(480, 640, 1000)
    assert raw_size(kf) == PRELUDE_LEN + HEADER_LEN + 921_600 + 1_228_800 + 1000 * 40
    assert raw_size(kf, "uint16_mm") == raw_size(kf) - 614_400


def _repack(data: bytes, **fields) -> bytes:
    """Rewrite prelude fields (and fix the CRC unless crc is given)."""
    magic, version, flags, header_len, payload_len, raw_len, crc = PRELUDE_STRUCT.unpack_from(data, 0)
    values = dict(magic=magic, version=version, flags=flags, header_len=header_len, payload_len=payload_len,
                  raw_len=raw_len, crc=crc)
    values.update(fields)
    body = data[PRELUDE_LEN:]
    return PRELUDE_STRUCT.pack(*values.values()) + body


def test_rejects_short_prelude():
    with pytest.raises(PacketError, match="shorter than the 24-byte prelude"):
        decode_keyframe(b"SKFP")


def test_rejects_truncated_body():
    data = encode_keyframe(make_keyframe())
    with pytest.raises(PacketError, match="truncated packet"):
        decode_keyframe(data[:-1])


def test_rejects_trailing_bytes():
    data = encode_keyframe(make_keyframe())
    with pytest.raises(PacketError, match="trailing bytes"):
        decode_keyframe(data + b"\0")


def test_rejects_bad_magic():
    with pytest.raises(PacketError, match="bad magic"):
        decode_keyframe(_repack(encode_keyframe(make_keyframe()), magic=b"PNG\0"))


@pytest.mark.parametrize("version", [0, 3, 65535])
def test_rejects_unknown_versions(version):
    with pytest.raises(PacketError, match=rf"unsupported packet version {version} \(this decoder reads versions 1 to 2\)"):
        decode_keyframe(_repack(encode_keyframe(make_keyframe()), version=version))


def test_rejects_a_version_2_packet_labelled_version_1():
    with pytest.raises(PacketError, match="bad header length 224, expected 208 for version 1"):
        decode_keyframe(_repack(encode_keyframe(make_keyframe()), version=1))


@pytest.mark.parametrize("flags", [0x0009, 0x0051, 0x0101])
def test_rejects_unknown_flags(flags):
    with pytest.raises(PacketError, match="unknown flags"):
        decode_keyframe(_repack(encode_keyframe(make_keyframe()), flags=flags))


def test_rejects_bad_header_length():
    with pytest.raises(PacketError, match="bad header length 200"):
        decode_keyframe(_repack(encode_keyframe(make_keyframe()), header_len=200))


def test_rejects_crc_mismatch():
    data = bytearray(encode_keyframe(make_keyframe()))
    data[-5] ^= 0xFF
    with pytest.raises(PacketError, match="CRC mismatch"):
        decode_keyframe(bytes(data))


def test_rejects_oversized_declaration_before_decompressing():
    data = encode_keyframe(make_keyframe())
    with pytest.raises(PacketError, match="oversized packet"):
        decode_keyframe(data, max_decoded_bytes=1000)


def _forge(kf: Keyframe, payload: bytes, raw_len: int, flags: int = 1, header: bytes | None = None) -> bytes:
    """A packet with a valid CRC around an arbitrary payload (what an attacker or a bug could send)."""
    good = encode_keyframe(kf, codec="none")
    header = good[PRELUDE_LEN : PRELUDE_LEN + HEADER_LEN] if header is None else header
    crc = zlib.crc32(payload, zlib.crc32(header))
    return PRELUDE_STRUCT.pack(b"SKFP", VERSION, flags, HEADER_LEN, len(payload), raw_len, crc) + header + payload


@pytest.mark.parametrize("codec", ["zlib", "zstd", "lz4"])
def test_rejects_decompression_bomb(codec):
    import lz4.frame
    import zstandard

    kf = make_keyframe(8, 8, 1)
    want = raw_size(kf) - PRELUDE_LEN - HEADER_LEN
    bomb_raw = bytes(50_000_000)  # 50 MB of zeros, a few kB compressed
    payload = {
        "zlib": lambda: zlib.compress(bomb_raw, 9),
        "zstd": lambda: zstandard.ZstdCompressor(level=3).compress(bomb_raw),
        "lz4": lambda: lz4.frame.compress(bomb_raw),
    }[codec]()
    flags = {"zlib": 1, "zstd": 2, "lz4": 3}[codec]
    with pytest.raises(PacketError, match="decompression bomb"):
        decode_keyframe(_forge(kf, payload, want, flags))


def test_rejects_short_decompressed_payload():
    kf = make_keyframe(8, 8, 1)
    want = raw_size(kf) - PRELUDE_LEN - HEADER_LEN
    with pytest.raises(PacketError, match="truncated stream"):
        decode_keyframe(_forge(kf, zlib.compress(bytes(want - 10)), want))


def test_rejects_garbage_compressed_payload():
    kf = make_keyframe(8, 8, 1)
    want = raw_size(kf) - PRELUDE_LEN - HEADER_LEN
    with pytest.raises(PacketError, match="corrupt zlib payload"):
        decode_keyframe(_forge(kf, b"\x00garbage" * 10, want))


def test_rejects_raw_length_disagreeing_with_header():
    kf = make_keyframe(8, 8, 1)
    want = raw_size(kf) - PRELUDE_LEN - HEADER_LEN
    with pytest.raises(PacketError, match="does not match the header"):
        decode_keyframe(_forge(kf, zlib.compress(bytes(want + 4)), want + 4))


def test_rejects_uncompressed_length_mismatch():
    kf = make_keyframe(8, 8, 1)
    want = raw_size(kf) - PRELUDE_LEN - HEADER_LEN
    with pytest.raises(PacketError, match="uncompressed payload is"):
        decode_keyframe(_forge(kf, bytes(want - 1), want, flags=0))


def test_rejects_implausible_header():
    kf = make_keyframe(8, 8, 1)
    good = encode_keyframe(kf, codec="none")
    header = bytearray(good[PRELUDE_LEN : PRELUDE_LEN + HEADER_LEN])
    struct.pack_into("<I", header, 16, 0)  # image_height = 0
    with pytest.raises(PacketError, match="implausible header"):
        decode_keyframe(_forge(kf, b"", 0, flags=0, header=bytes(header)))


def test_encode_rejects_inconsistent_keyframe():
    kf = make_keyframe()
    kf.descriptors = kf.descriptors[:-1]
    with pytest.raises(ValueError, match="disagree"):
        encode_keyframe(kf)


def test_real_tum_frame_sizes(shared_data):
    from simulator.world.tum import TumSequence

    seq = TumSequence(shared_data / "tum" / "fr1_desk_9")
    frame = seq[0]
    kf = Keyframe(0, 0, frame.timestamp_s, TUM_FR1, np.eye(4), frame.rgb, frame.depth_m,
                  np.zeros((1000, 2), np.float32), np.zeros((1000, 32), np.uint8))
    data = encode_keyframe(kf)
    assert len(data) < 0.6 * raw_size(kf)  # zlib on real RGB-D: well under the raw 2.19 MB
    assert_same(kf, decode_keyframe(data))


@pytest.mark.parametrize(("codec", "flags"), [("zstd", 2), ("lz4", 3)])
def test_rejects_garbage_zstd_and_lz4_payloads(codec, flags):
    kf = make_keyframe(8, 8, 1)
    want = raw_size(kf) - PRELUDE_LEN - HEADER_LEN
    with pytest.raises(PacketError, match=f"corrupt {codec} payload|truncated stream"):
        decode_keyframe(_forge(kf, b"\x00garbage" * 10, want, flags))


def _compress(codec: str, raw: bytes) -> bytes:
    import lz4.frame
    import zstandard

    return {"zlib": lambda: zlib.compress(raw, 6), "zstd": lambda: zstandard.ZstdCompressor(level=3).compress(raw),
            "lz4": lambda: lz4.frame.compress(raw)}[codec]()


@pytest.mark.parametrize("codec", ["zlib", "zstd", "lz4"])
@pytest.mark.parametrize("trailer", ["second frame", "garbage", "zero padding"])
def test_rejects_data_after_the_compressed_stream_for_every_codec(codec, trailer):
    """Under a valid CRC: issue 18 found zstd accepted a second frame, garbage or padding after its frame."""
    kf = make_keyframe(8, 8, 1)
    good = encode_keyframe(kf, codec="none")
    raw = good[PRELUDE_LEN + HEADER_LEN :]
    stream = _compress(codec, raw)
    extra = {"second frame": _compress(codec, raw), "garbage": b"\x13garbage!", "zero padding": bytes(16)}[trailer]
    flags = {"zlib": 1, "zstd": 2, "lz4": 3}[codec]
    assert_same(kf, decode_keyframe(_forge(kf, stream, len(raw), flags)))  # the stream alone is fine
    with pytest.raises(PacketError, match=r"unused data|truncated stream|corrupt"):
        decode_keyframe(_forge(kf, stream + extra, len(raw), flags))


def test_zstd_frames_without_a_content_size_are_bounded():
    import zstandard

    kf = make_keyframe(8, 8, 1)
    raw = encode_keyframe(kf, codec="none")[PRELUDE_LEN + HEADER_LEN :]
    plain = zstandard.ZstdCompressor(level=3, write_content_size=False)
    assert_same(kf, decode_keyframe(_forge(kf, plain.compress(raw), len(raw), 2)))
    with pytest.raises(PacketError, match="corrupt zstd payload"):
        decode_keyframe(_forge(kf, plain.compress(bytes(50_000_000)), len(raw), 2))


@pytest.mark.parametrize("value", [None, "SKFP", 5, [1, 2, 3], np.zeros(300, np.uint8), 1.5])
def test_input_that_is_not_bytes_is_a_packet_error(value):
    with pytest.raises(PacketError, match=r"a packet must be bytes, got "):
        decode_keyframe(value)


def _header_with(kf: Keyframe, **changes: float) -> tuple[Keyframe, bytes]:
    """Re-encode `kf` with header values changed (bypassing the encoder's own checks)."""
    from simulator.slam.packet import HEADER_STRUCT

    good = encode_keyframe(kf, codec="none")
    fields = list(HEADER_STRUCT.unpack(good[PRELUDE_LEN : PRELUDE_LEN + HEADER_LEN]))
    names = ["agent", "seq", "segment", "n", "h", "w", "iw", "ih", "t", "fx", "fy", "cx", "cy", "depth_factor"]
    for name, value in changes.items():
        if name.startswith("pose"):
            fields[14 + int(name[4:])] = value
        else:
            fields[names.index(name)] = value
    return kf, _forge(kf, good[PRELUDE_LEN + HEADER_LEN :], len(good) - PRELUDE_LEN - HEADER_LEN, 0,
                      HEADER_STRUCT.pack(*fields))


@pytest.mark.parametrize(("changes", "message"), [
    ({"t": float("nan")}, "non-finite value"), ({"t": float("inf")}, "non-finite value"),
    ({"fx": float("inf")}, "non-finite value"), ({"cy": float("nan")}, "non-finite value"),
    ({"depth_factor": float("-inf")}, "non-finite value"), ({"pose3": float("nan")}, "non-finite value"),
    ({"pose0": float("inf")}, "non-finite value"),
    ({"iw": 640}, r"intrinsics are for a 640x8 image, the packet carries 8x8"),
    ({"ih": 9}, r"intrinsics are for a 8x9 image"),
    ({"fx": 0.0}, r"implausible intrinsics: fx 0.0"), ({"depth_factor": -1.0}, r"implausible intrinsics"),
    ({"pose0": 2.0}, r"not a rigid transform"), ({"pose15": 0.5}, r"not a rigid transform"),
])
def test_rejects_header_values_a_crc_does_not_vouch_for(changes, message):
    kf, packet = _header_with(make_keyframe(8, 8, 1), **changes)
    with pytest.raises(PacketError, match=message):
        decode_keyframe(packet)


# ---------------------------------------------------------------------------------- version 2: camera model
GOLDEN = Path(__file__).resolve().parents[1] / "golden" / "packets"


@pytest.mark.parametrize(("name", "depth_atol"), [("v1_zlib_float32_m.bin", 0.0), ("v1_none_uint16_mm.bin", 5e-4)])
def test_version_1_packets_are_still_read(name, depth_atol):
    """Packets written by the version-1 encoder (committed bytes) decode to the keyframe they held: an RGB-D
    camera with a colour image."""
    data = (GOLDEN / name).read_bytes()
    assert packet_info(data).version == 1
    kf = decode_keyframe(data)
    assert_same(make_keyframe(h=6, w=8, n=3, seed=4), kf, depth_atol)
    assert kf.camera_type is CameraType.RGBD and kf.baseline_m == 0.0 and kf.rgb.shape == (6, 8, 3)


def make_stereo_keyframe(h: int = 48, w: int = 64, n: int = 20) -> Keyframe:
    kf = make_keyframe(h, w, n)
    kf.rgb = kf.rgb[:, :, 0].copy()
    kf.camera_type, kf.baseline_m = CameraType.STEREO, 0.11
    return kf


@pytest.mark.parametrize("codec", CODECS)
def test_stereo_grey_keyframe_round_trip(codec):
    kf = make_stereo_keyframe()
    data = encode_keyframe(kf, codec, LEVELS[codec])
    assert packet_info(data).version == VERSION == 2
    out = decode_keyframe(data)
    assert_same(kf, out)
    assert out.camera_type is CameraType.STEREO and out.baseline_m == 0.11 and out.rgb.shape == (48, 64)
    assert len(encode_keyframe(kf, "none")) == raw_size(kf) == PRELUDE_LEN + HEADER_LEN + 48 * 64 * 5 + 20 * 40


def _camera_fields(kf: Keyframe, camera_id: int, channels: int, baseline_m: float) -> bytes:
    from simulator.slam.packet import HEADER_STRUCT

    good = encode_keyframe(kf, codec="none")
    fields = list(HEADER_STRUCT.unpack(good[PRELUDE_LEN : PRELUDE_LEN + HEADER_LEN]))
    fields[30:] = [camera_id, channels, baseline_m]
    return _forge(kf, good[PRELUDE_LEN + HEADER_LEN :], len(good) - PRELUDE_LEN - HEADER_LEN, 0,
                  HEADER_STRUCT.pack(*fields))


@pytest.mark.parametrize(("camera", "message"), [
    ((2, 3, 0.0), r"unknown camera model: type 2"), ((0, 2, 0.0), r"unknown camera model: type 0, 2 image channels"),
    ((1, 3, float("nan")), r"unknown camera model: .* baseline nan"), ((1, 3, 0.0), r"stereo camera's baseline"),
    ((1, 3, -0.1), r"stereo camera's baseline"), ((1, 3, 5000.0), r"stereo camera's baseline"),
    ((0, 3, 0.1), r"an RGB-D camera has no baseline, got baseline_m 0.1"),
])
def test_rejects_camera_models_that_are_not_one(camera, message):
    with pytest.raises(PacketError, match=message):
        decode_keyframe(_camera_fields(make_keyframe(8, 8, 1), *camera))


def test_channels_that_disagree_with_the_payload_are_rejected():
    """A colour packet relabelled grey declares the wrong payload size."""
    with pytest.raises(PacketError, match="does not match the header"):
        decode_keyframe(_camera_fields(make_keyframe(8, 8, 1), 0, 1, 0.0))


def test_encoder_refuses_a_camera_model_that_is_not_one():
    kf = make_stereo_keyframe()
    kf.baseline_m = 0.0
    with pytest.raises(ValueError, match="stereo camera's baseline"):
        encode_keyframe(kf)
