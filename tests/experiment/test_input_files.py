"""The one error boundary for user files (simulator.input_files) and the schema's stated bounds:
every hostile file of issue 18 ends as one line naming file, key and value, fast."""

import json
import os
import shutil
import subprocess
import sys

import pytest

from simulator.errors import ConfigError, DataError
from simulator.experiment.runner import simulate
from simulator.experiment.scenario import config_hash, load_scenario, run_folder_name
from simulator.input_files import MAX_YAML_DEPTH, read_json, read_yaml
from simulator.paths import shared_data_dir
from simulator.rng import MAX_SEED, component_rng
from simulator.system.cost_model import load_cost_model
from tests.experiment.helpers import assert_one_line_error

BASE = "name: t\nduration_s: 10\n"


def write(tmp_path, text, name="bad.yaml"):
    path = tmp_path / name
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return path


def alias_bomb(levels: int = 9, width: int = 10) -> str:
    lines = ["name: t", "duration_s: 10", "description: &a0 [x]"]
    for i in range(1, levels + 1):
        lines.append(f"l{i}: &a{i} [{', '.join([f'*a{i - 1}'] * width)}]")
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize(
    "content,message",
    [
        (b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR", r"bad.yaml: a binary file \(it holds NUL bytes\), not text$"),
        ("name: caf\xe9\n".encode("latin-1"), r"bad.yaml: not UTF-8 text \(byte 0xe9 at line 1, column 10\)"),
        ("a: " + "[" * 5000 + "]" * 5000 + "\n", rf"bad.yaml:1:\d+: nested deeper than {MAX_YAML_DEPTH} levels$"),
        ("a:\n" + "".join("  " * i + "- \n" for i in range(1, 200)), r"nested deeper than 64 levels$"),
        (alias_bomb(), r"bad.yaml: more than 200,000 values once its aliases are expanded \(an alias bomb\?\)$"),
        ("a: &x [1, *x]\n", r"bad.yaml:1:4: an alias refers to a node that contains it"),
        ("a: *nope\n", r"bad.yaml:1:4: YAML syntax error: found undefined alias 'nope'"),
        ("? [1, 2]\n: x\n", r"bad.yaml:1:3: YAML syntax error: found unhashable key"),
        ("a: !!python/object:os.system x\n", r"YAML syntax error: could not determine a constructor"),
    ],
)
def test_hostile_yaml_is_one_line(tmp_path, content, message):
    path = write(tmp_path, content)
    assert_one_line_error(lambda: load_scenario(path), message, within_s=2.0, error=ConfigError)  # not expanded


def test_a_folder_or_a_pipe_is_not_read(tmp_path):
    with pytest.raises(ConfigError, match=r"d.yaml: is a folder, not a file"):
        load_scenario(tmp_path / "d.yaml" if (tmp_path / "d.yaml").mkdir() is None else None)
    fifo = tmp_path / "p.yaml"
    os.mkfifo(fifo)
    with pytest.raises(ConfigError, match=r"p.yaml: is a device, pipe or socket, not a regular file"):
        load_scenario(fifo)  # a reader would block forever


@pytest.mark.parametrize(
    "body,message",
    [
        ("link: {uplink: {bandwidth_mbps: .inf}}\n", r"bad.yaml: link.uplink.bandwidth_mbps must be a finite number, got inf$"),
        ("link: {uplink: {bandwidth_mbps: 1e400}}\n", r"link.uplink.bandwidth_mbps must be a finite number, got inf$"),
        ("link: {uplink: {loss: {model: bernoulli, rate: .nan}}}\n", r"link.uplink.loss.rate must be a finite number, got nan"),
        ("link: {uplink: {outages: {windows_s: [[1, .inf]]}}}\n", r"link.uplink.outages.windows_s\[0\]\[1\] must be a finite"),
        ("link: {uplink: {bandwidth_mbps: 1e308}}\n", r"uplink.bandwidth_mbps must be in \[0.001, 1e6\] Mbit/s, got 1e\+308$"),
        ("link: {downlink: {bandwidth_mbps: 1e308}}\n", r"downlink.bandwidth_mbps must be in \[0.001, 1e6\] Mbit/s"),
        ("synthetic: {mean_size_mb: 1e308}\n", r"synthetic.mean_size_mb must be in \[1e-6, 10000\] MB, got 1e\+308$"),
        ("memory: {base_mb: 1e308}\n", r"memory.base_mb must be in \[0, 1e9\] MB, got 1e\+308$"),
        ("protocol: {budget_mb: 1e308}\n", r"protocol.budget_mb must be in \(0, 1e9\] MB, got 1e\+308$"),
        ("protocol: {backoff_factor: 1e308}\n", r"protocol.backoff_factor must be in \[1, 1000\], got 1e\+308$"),
        ("protocol: {backoff_factor: 0.5}\n", r"protocol.backoff_factor must be in \[1, 1000\], got 0.5$"),
        ("duration_s: 1e10\n", r"duration_s must be in \(0, 1e9\] s, got 10000000000.0$"),
        ("synthetic: {rate_hz: 1e7}\n", r"synthetic.rate_hz must be in \[1e-6, 1e6\] Hz, got 10000000.0$"),
        ("agents: 2000000\n", r"agents must be in \[1, 1000000\], got 2000000$"),
        ("link: {uplink: {mtu_bytes: 10}}\n", r"link.uplink.mtu_bytes must be in \[68, 65535\] bytes, got 10$"),
        ("link: {uplink: {trace: {format: pensieve, path: x, scale: .inf}}}\n", r"trace.scale must be a finite number"),
        ("agents: " + "9" * 4000 + "\n", r"agents must be in \[1, 1000000\], got 999999999999\.\.\. \(an integer of 4,000 digits\)$"),
        ("agents: " + "9" * 5000 + "\n", r"bad.yaml: a value cannot be read: Exceeds the limit \(4300 digits\)"),
        ("link: {uplink: {bandwidth_mbps: 1e6}}\nsynthetic: {mean_size_mb: 1e4}\n",
         r"bad.yaml: \(top level\): a keyframe of 10,000,000,000 bytes is 6,666,667 packets of link.uplink.mtu_bytes, "
         r"more than its queue holds \(link.uplink.queue.packets: 1,000\): it could never be sent"),
        ("link: {uplink: {bandwidth_mbps: 10, queue: {bytes: 1000}}}\n",
         r"a keyframe of 500,000 bytes is larger than link.uplink.queue.bytes \(1,000\): it could never be sent"),
        ("link: {downlink: {bandwidth_mbps: 10, queue: {packets: 1}}}\nprotocol: {ack_size_bytes: 3000}\n",
         r"an ACK of 3,000 bytes is 2 packets of link.downlink.mtu_bytes, more than its queue holds"),
        ("seed: true\n", r"bad.yaml: seed must be an integer, got True$"),
        ("seed: 1.0\n", r"seed must be an integer, got 1.0$"),
        ("seed: '7'\n", r"seed must be an integer, got '7'$"),
        ("seed: -1\n", rf"seed must be in \[0, {MAX_SEED}\], got -1$"),
        (f"seed: {2**63}\n", rf"seed must be in \[0, {MAX_SEED}\], got {2**63}$"),
        ("name: \"a\\0b\"\n", r"bad.yaml: name must not hold control characters \(NUL, newline, ...\), got 'a\\x00b'$"),
        ("name: " + "n" * 300 + "\n", r"name must be at most 200 characters \(it has 300\)"),
        ("name: '  '\n", r"name must be a non-empty name"),
    ],
)
def test_out_of_range_and_non_finite_values_name_key_and_bound(tmp_path, body, message):
    path = write(tmp_path, BASE + body)
    assert_one_line_error(lambda: load_scenario(path), message, error=ConfigError)


def test_the_bounds_themselves_run_and_complete():
    """At the stated limits the numbers still make sense: a 1 Tbit/s link delivers everything."""
    from simulator.experiment.metrics import run_metrics
    from simulator.experiment.scenario import scenario_from_dict

    scenario = scenario_from_dict({
        "name": "edge", "duration_s": 5, "drain_s": 5, "agents": 2,
        "link": {"uplink": {"bandwidth_mbps": 1e6, "queue": {"bytes": 10**15}}, "downlink": {"bandwidth_mbps": 1e6}},
        "synthetic": {"rate_hz": 2, "mean_size_mb": 100},
        "protocol": {"budget_mb": 1e9, "backoff_factor": 1000}, "memory": {"base_mb": 1e9},
    })
    metrics = run_metrics(simulate(scenario))
    assert metrics["keyframes_generated"] > 0
    assert metrics["keyframes_acked"] == metrics["keyframes_generated"]


def test_folder_names_from_scenario_names_stay_inside_the_results_folder(tmp_path):
    scenario = load_scenario(write(tmp_path, "name: ../../../../tmp/x\nduration_s: 1\n"))
    assert run_folder_name(scenario) == f"_.._.._.._tmp_x-{config_hash(scenario)}"
    long = load_scenario(write(tmp_path, f"name: {'é/' * 100}\nduration_s: 1\n"))
    assert "/" not in run_folder_name(long) and len(run_folder_name(long)) <= 80 + 17


def test_seeds_are_used_whole():
    """Seed 1 and 2^32 + 1 used to share every stream (only the low 32 bits were used)."""
    low = component_rng(1, "uplink", 0, "loss").random(4)
    high = component_rng(2**32 + 1, "uplink", 0, "loss").random(4)
    assert not (low == high).any()
    # below 2^32 the streams are the ones every result so far was computed with (goldens unchanged)
    import zlib

    import numpy as np

    old = np.random.default_rng(np.random.SeedSequence([1, *(zlib.crc32(n.encode()) for n in ("uplink", "0", "loss"))]))
    assert (old.random(4) == component_rng(1, "uplink", 0, "loss").random(4)).all()
    with pytest.raises(ValueError, match="seed must be an integer"):
        component_rng(-1, "x")


def test_whole_seeds_give_different_runs(tmp_path):
    from simulator.experiment.metrics import run_metrics

    body = BASE + "link: {uplink: {bandwidth_mbps: 20, loss: {model: bernoulli, rate: 0.3}}}\n"
    runs = [load_scenario(write(tmp_path, body + f"seed: {seed}\n", f"s{seed}.yaml")) for seed in (1, 2**32 + 1)]
    latencies = [run_metrics(simulate(s))["upload_latency_s"] for s in runs]
    assert latencies[0] != latencies[1]


def test_json_files_go_through_the_same_door(tmp_path):
    deep = write(tmp_path, "[" * 100_000 + "]" * 100_000, "deep.json")
    with pytest.raises(DataError, match=r"deep.json: nested too deeply to read"):
        read_json(deep, error=DataError)
    with pytest.raises(DataError, match=r"inf.json: a.b\[1\] must be a finite number, got inf"):
        read_json(write(tmp_path, '{"a": {"b": [1, Infinity]}}', "inf.json"), error=DataError)
    with pytest.raises(DataError, match=r"big.json: x must be a finite number, got inf"):
        read_json(write(tmp_path, '{"x": 1e400}', "big.json"), error=DataError)
    with pytest.raises(DataError, match=r"cal.json: not UTF-8 text"):
        load_cost_model(write(tmp_path, b'{"a": "\xff"}', "cal.json"))
    with pytest.raises(DataError, match=r"cal2.json:1:2: JSON syntax error"):
        load_cost_model(write(tmp_path, "{oops", "cal2.json"))


def test_yaml_reader_keeps_ordinary_documents(tmp_path):
    path = write(tmp_path, "a: &x {b: [1, 2.5, null, true]}\nc: *x\n", "ok.yaml")
    assert read_yaml(path) == {"a": {"b": [1, 2.5, None, True]}, "c": {"b": [1, 2.5, None, True]}}
    assert read_yaml(write(tmp_path, "\ufeffa: 1\n", "bom.yaml")) == {"a": 1}


@pytest.mark.parametrize("content", [b"\xff\xfe\0n\0a\0", alias_bomb().encode(), ("a: " + "[" * 3000).encode()])
def test_cli_prints_one_line_and_exits_2(tmp_path, content):
    path = write(tmp_path, content)
    proc = subprocess.run([sys.executable, "-m", "simulator", "run", str(path)], capture_output=True, text=True,
                          check=False, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert proc.stderr.startswith(f"slamsim run: error: {path}")


def test_written_json_never_holds_non_finite_numbers(tmp_path):
    """run.json is written with allow_nan=False: a config cannot carry an infinity into it."""
    from simulator.experiment.scenario import scenario_from_dict

    with pytest.raises(ConfigError, match=r"<api>: drain_s must be a finite number, got inf"):
        scenario_from_dict({"name": "t", "duration_s": 1, "drain_s": float("inf")}, "<api>")
    assert json.dumps({"ok": 1}, allow_nan=False)


def _tum_copy(tmp_path):
    source = shared_data_dir() / "tum" / "fr1_desk_9"
    target = tmp_path / "seq"
    shutil.copytree(source, target)
    return target


@pytest.mark.parametrize(("file", "content", "message"), [
    ("rgb.txt", "# rgb\n1305031453.359684 rgb/1305031453.359684.png\ncaf\xe9\n".encode("latin-1"),
     r"rgb.txt: not UTF-8 text \(byte 0xe9 at line 3, column 4\)"),
    ("depth.txt", b"nan depth/x.png\n", r"depth.txt:1: the timestamp must be a finite number, got 'nan'"),
    ("camera.yaml", alias_bomb().encode(), r"camera.yaml: more than 200,000 values once its aliases are expanded"),
    ("camera.yaml", b"fx: .nan\nfy: 1\ncx: 1\ncy: 1\nwidth: 640\nheight: 480\n", r"camera.yaml: fx must be a finite number"),
])
def test_sequence_files_go_through_the_same_door(tmp_path, file, content, message):
    from simulator.world.tum import TumSequence

    sequence = _tum_copy(tmp_path)
    (sequence / file).write_bytes(content)
    with pytest.raises(DataError, match=message) as info:
        TumSequence(sequence)
    assert "\n" not in str(info.value)
