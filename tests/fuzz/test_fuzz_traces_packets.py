"""Fuzzing trace files and keyframe packets: a trace either loads into a curve whose answers are
finite and increasing, or is a one-line DataError naming the file; a packet mutated under a valid
CRC (so the decoder's own checks are what stands) either decodes to a keyframe with finite,
consistent header values, or is a PacketError."""

import math
import struct
import tempfile
import zlib
from pathlib import Path

import numpy as np
from hypothesis import event, given
from hypothesis import strategies as st

from simulator.camera import CameraIntrinsics
from simulator.errors import DataError, PacketError
from simulator.net.config import TraceConfig
from simulator.net.traces import load_trace_curve
from simulator.slam.keyframe import Keyframe
from simulator.slam.packet import HEADER_LEN, PRELUDE_LEN, decode_keyframe, encode_keyframe
from tests.fuzz.strategies import EXTREME_FLOATS, EXTREME_INTS, fuzz_settings

tokens = st.one_of(
    st.integers(0, 5000).map(str), st.sampled_from([str(v) for v in EXTREME_INTS + EXTREME_FLOATS]),
    st.floats().map(repr), st.sampled_from(["", "x", "1e400", "-0", "+5", "1_0", "0x10", "\t", "nan", "∞"]),
)
line = st.lists(tokens, min_size=0, max_size=3).map(" ".join)
trace_text = st.one_of(
    st.lists(line, max_size=30).map("\n".join),
    st.lists(st.integers(0, 2000), min_size=1, max_size=40).map(lambda v: "\n".join(map(str, sorted(v)))),
    st.lists(st.tuples(st.floats(0, 100), st.floats(-1, 50)), min_size=1, max_size=20).map(
        lambda rows: "\n".join(f"{t} {r}" for t, r in sorted(rows))),
    st.binary(max_size=60).map(lambda b: b.decode("latin-1")),
)


@fuzz_settings(300)
@given(trace_text, st.sampled_from(["mahimahi", "pensieve"]), st.sampled_from([1.0, 1e-6, 1e6, 0.5]))
def test_trace_files_load_into_sound_curves_or_name_the_file(text, fmt, scale):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "t.trace"
        path.write_bytes(text.encode("utf-8", "surrogatepass") if isinstance(text, str) else text)
        try:
            curve = load_trace_curve(TraceConfig(format=fmt, path=path, scale=scale))
        except DataError as exc:
            assert "\n" not in str(exc) and str(exc).startswith(str(path)), str(exc)
            event("refused")
            return
    event("loaded")
    previous = 0.0
    for megabytes in (0.0015, 0.5, 3.0, 40.0):
        done_s = curve.time_for(megabytes * 1e6)
        assert math.isfinite(done_s) and done_s >= previous
        assert curve.bytes_by(done_s) >= megabytes * 1e6 * (1 - 1e-9)
        previous = done_s


def _keyframe(seed: int) -> Keyframe:
    rng = np.random.default_rng(seed)
    h, w, n = 6, 8, 3
    return Keyframe(agent_id=1, seq=2, timestamp_s=12.5, intrinsics=CameraIntrinsics(50.0, 50.0, 4.0, 3.0, w, h),
                    pose_world_cam=np.eye(4), rgb=rng.integers(0, 256, (h, w, 3), dtype=np.uint8),
                    depth_m=rng.uniform(0, 4, (h, w)).astype(np.float32),
                    keypoints_uv=rng.uniform(0, 6, (n, 2)).astype(np.float32),
                    descriptors=rng.integers(0, 256, (n, 32), dtype=np.uint8))


PACKETS = {codec: encode_keyframe(_keyframe(0), codec=codec) for codec in ("none", "zlib", "zstd", "lz4")}


def _with_valid_crc(data: bytearray) -> bytes:
    """Recompute the prelude's CRC over what follows it, as a sender with a bug would."""
    if len(data) >= PRELUDE_LEN:
        crc = zlib.crc32(bytes(data[PRELUDE_LEN:]))
        struct.pack_into("<I", data, 20, crc)
    return bytes(data)


mutation = st.one_of(
    st.tuples(st.just("flip"), st.integers(0, 10**6), st.integers(0, 255)),
    st.tuples(st.just("cut"), st.integers(0, 10**6), st.just(0)),
    st.tuples(st.just("append"), st.integers(1, 64), st.integers(0, 255)),
    st.tuples(st.just("insert"), st.integers(0, 10**6), st.integers(0, 255)),
    st.tuples(st.just("float"), st.integers(0, 13), st.sampled_from(range(len(EXTREME_FLOATS)))),
)


def _mutate(packet: bytes, steps: list[tuple[str, int, int]], fix_crc: bool) -> bytes:
    data = bytearray(packet)
    for kind, at, value in steps:
        if kind == "flip" and data:
            data[at % len(data)] ^= value or 1
        elif kind == "cut":
            del data[at % (len(data) + 1):]
        elif kind == "append":
            data += bytes([value]) * at
        elif kind == "insert":
            data[at % (len(data) + 1):at % (len(data) + 1)] = bytes([value])
        elif kind == "float" and len(data) >= PRELUDE_LEN + HEADER_LEN:  # a header float: t, fx ... pose
            offset = PRELUDE_LEN + 32 + 8 * (at if at < 6 else 6 + at)
            struct.pack_into("<d", data, min(offset, PRELUDE_LEN + HEADER_LEN - 8), EXTREME_FLOATS[value])
    return _with_valid_crc(data) if fix_crc else bytes(data)


@fuzz_settings(400)
@given(st.sampled_from(sorted(PACKETS)), st.lists(mutation, min_size=1, max_size=3), st.booleans())
def test_mutated_packets_decode_soundly_or_are_packet_errors(codec, steps, fix_crc):
    data = _mutate(PACKETS[codec], steps, fix_crc)
    try:
        kf = decode_keyframe(data)
    except PacketError as exc:
        assert "\n" not in str(exc)
        event("rejected")
        return
    event("decoded")
    header = [kf.timestamp_s, kf.intrinsics.fx, kf.intrinsics.fy, kf.intrinsics.cx, kf.intrinsics.cy]
    assert all(math.isfinite(v) for v in header) and np.isfinite(kf.pose_world_cam).all()
    assert (kf.intrinsics.width, kf.intrinsics.height) == (kf.rgb.shape[1], kf.rgb.shape[0])
    assert kf.depth_m.shape == kf.rgb.shape[:2] and len(kf.keypoints_uv) == len(kf.descriptors)
    assert decode_keyframe(encode_keyframe(kf, codec="none")).seq == kf.seq  # what was accepted round-trips


@fuzz_settings(50)
@given(st.one_of(st.none(), st.integers(), st.text(max_size=8), st.lists(st.integers(0, 255), max_size=8),
                 st.floats(), st.just(np.zeros(300, np.uint8)), st.just(memoryview(PACKETS["zlib"]))))
def test_anything_that_is_not_a_packet_is_a_packet_error(value):
    try:
        decode_keyframe(value)
    except PacketError:
        return
    assert isinstance(value, memoryview)  # the one real packet in the list
