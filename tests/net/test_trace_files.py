"""Bad trace contents of issue 18 name the file and the line (a DataError, one line), and a trace
whose capacity is outside the bandwidth bounds is refused before a run starts."""

import pytest

from simulator.errors import DataError
from simulator.net.config import TraceConfig
from simulator.net.traces import load_trace_curve


def load(tmp_path, fmt, text, scale=1.0):
    path = tmp_path / "t.trace"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return load_trace_curve(TraceConfig(format=fmt, path=path, scale=scale))


@pytest.mark.parametrize(("fmt", "text", "message"), [
    ("pensieve", "0 0\n1 0\n2 0\n", r"t.trace: mean capacity 0 Mbit/s .* every rate is 0, the trace never delivers$"),
    ("pensieve", "0 5\n1 -2\n", r"t.trace:2: throughput must be >= 0 Mbit/s, got -2$"),
    ("pensieve", "0 5\nnan 2\n", r"t.trace:2: expected `time_s throughput_mbps` \(finite numbers\), got 'nan 2'$"),
    ("pensieve", "0 inf\n1 2\n", r"t.trace:1: expected `time_s throughput_mbps` \(finite numbers\)"),
    ("pensieve", "0 5\n1 1e400\n", r"t.trace:2: expected `time_s throughput_mbps` \(finite numbers\)"),
    ("pensieve", "0 5\n0 6\n", r"t.trace:2: times must increase, 0 follows 0.0$"),
    ("pensieve", "0 5\n1\n", r"t.trace:2: expected `time_s throughput_mbps`, got '1'$"),
    ("pensieve", "0 5\n", r"t.trace: needs >= 2 rows of `time_s throughput_mbps`, got 1$"),
    ("pensieve", "0 1e-300\n1 1e-300\n", r"t.trace: mean capacity 1e-300 Mbit/s \(trace.scale 1\) must be in \[0.001, 1e6\]"),
    ("mahimahi", "1\n" + str(2**63 + 5) + "\n", r"t.trace:2: timestamp must be in \[0, 1000000000000\] ms, got 9223"),
    ("mahimahi", "-5\n10\n", r"t.trace:1: timestamp must be in \[0, 1000000000000\] ms, got -5$"),
    ("mahimahi", "5\n3\n", r"t.trace:2: timestamps must be non-decreasing, 3 follows 5$"),
    ("mahimahi", "5\nfast\n", r"t.trace:2: expected an integer millisecond timestamp, got 'fast'$"),
    ("mahimahi", "\n\n", r"t.trace: empty Mahimahi trace$"),
    ("mahimahi", "0\n0\n", r"t.trace: the last timestamp \(the period\) must be > 0$"),
    ("mahimahi", b"1\n\xff\xfe2\n", r"t.trace: not UTF-8 text \(byte 0xff at line 2, column 1\)"),
    ("mahimahi", b"\0\0\0\x01", r"t.trace: a binary file"),
])
def test_bad_trace_contents_name_file_and_line(tmp_path, fmt, text, message):
    with pytest.raises(DataError, match=message) as info:
        load(tmp_path, fmt, text)
    assert "\n" not in str(info.value)


def test_trace_capacity_times_scale_is_held_to_the_bandwidth_bounds(tmp_path):
    assert load(tmp_path, "mahimahi", "1\n").mean_rate_bytes_per_s == 1.5e6  # 12 Mbit/s
    with pytest.raises(DataError, match=r"mean capacity 1.2e\+07 Mbit/s \(trace.scale 1e\+06\) must be in"):
        load(tmp_path, "mahimahi", "1\n", scale=1e6)
    with pytest.raises(DataError, match=r"mean capacity 1.2e-05 Mbit/s"):
        load(tmp_path, "mahimahi", "1\n", scale=1e-6)
    curve = load(tmp_path, "pensieve", "0 0\n1 4\n")  # zero-rate rows are fine while some capacity remains
    assert curve.time_for(1e6) > 0
