"""Every validation branch of the scenario loader names the file, the key path and the value."""

import pytest

from simulator.errors import ConfigError
from simulator.experiment.scenario import config_hash, load_scenario, set_dotted

BASE = "name: t\nduration_s: 10\n"


def write(tmp_path, text, name="bad.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "body,message",
    [
        (
            "link:\n  uplink:\n    loss: {model: bernoulli, rate: 1.5}\n",
            r"bad.yaml: link.uplink.loss.rate must be in \[0, 1\], got 1.5$",
        ),
        ("link:\n  uplink:\n    bandwidth_mbps: -5\n", r"bad.yaml: link.uplink.bandwidth_mbps must be in \[0.001, 1e6\] Mbit/s, got -5$"),
        (
            "link:\n  uplink:\n    bandwith_mbps: 5\n",
            r"bad.yaml: link.uplink: unknown key 'bandwith_mbps' \(did you mean 'bandwidth_mbps'\?\)",
        ),
        ("protocl: {window: 2}\n", r"bad.yaml: \(top level\): unknown key 'protocl' \(did you mean 'protocol'\?\)"),
        (
            "link:\n  uplink:\n    outages: {windows_s: [[1, 5], [4, 8]]}\n",
            r"link.uplink.outages: windows overlap: \[1.0, 5.0\] and \[4.0, 8.0\]",
        ),
        ("link:\n  uplink:\n    outages: {windows_s: [[5, 1]]}\n", r"window \[5.0, 1.0\] must end after it starts"),
        ("link:\n  uplink:\n    delay_ms: fast\n", r"link.uplink.delay_ms must be a number, got 'fast'"),
        ("protocol: {window: 2.5}\n", r"protocol.window must be an integer, got 2.5"),
        (
            "link:\n  uplink:\n    jitter_distribution: gaussian\n",
            r"jitter_distribution must be one of 'uniform', 'normal', 'pareto' or 'paretonormal', got 'gaussian'",
        ),
        (
            "link:\n  uplink:\n    loss: {model: gilbert}\n",
            r"link.uplink.loss: 'model' must be one of .*, got 'gilbert'",
        ),
        (
            "link:\n  uplink: {bandwidth_mbps: 5, trace: {format: mahimahi, path: x}}\n",
            r"give either bandwidth_mbps or trace, not both",
        ),
        ("protocol: {policy: drop_random}\n", r"protocol.policy must be one of"),
        ("agents: 2\nlink: {agents_per_cell: 5}\n", r"agents_per_cell \(5\) is larger than agents \(2\)"),
        ("backend: {anchoring: known_initial_poses}\n", r"known_initial_poses needs source: world"),
        ("backend: {anchoring: gps}\n", r"backend.anchoring must be one of"),
        ("protocol: {ack_timeout_ms: 5000, max_timeout_ms: 1000}\n", r"max_timeout_ms \(1000.0\) must be >= ack_timeout_ms \(5000.0\)"),
    ],
)
def test_bad_values_name_file_path_and_value(tmp_path, body, message):
    with pytest.raises(ConfigError, match=message):
        load_scenario(write(tmp_path, BASE + body))


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match=r"nope.yaml: no such file"):
        load_scenario(tmp_path / "nope.yaml")


def test_yaml_syntax_error_names_the_line(tmp_path):
    with pytest.raises(ConfigError, match=r"bad.yaml:3:\d+: YAML syntax error"):
        load_scenario(write(tmp_path, "name: t\nduration_s: 10\n  oops: [\n"))


def test_required_key_and_non_mapping(tmp_path):
    with pytest.raises(ConfigError, match=r"bad.yaml: name is required"):
        load_scenario(write(tmp_path, "duration_s: 10\n"))
    with pytest.raises(ConfigError, match=r"expected a mapping of keys at the top level, got list"):
        load_scenario(write(tmp_path, "- 1\n- 2\n"))
    with pytest.raises(ConfigError, match=r"the file is empty"):
        load_scenario(write(tmp_path, ""))


def test_overrides_and_hash(tmp_path):
    path = write(tmp_path, BASE, "ok.yaml")
    a = load_scenario(path)
    b = load_scenario(path, overrides={"link.uplink.bandwidth_mbps": 5})
    assert b.link.uplink.bandwidth_mbps == 5
    assert config_hash(a) != config_hash(b) and config_hash(a) == config_hash(load_scenario(path))
    with pytest.raises(ConfigError, match=r"name is not a mapping"):
        set_dotted({"name": "x"}, "name.sub", 1)


def test_every_shipped_scenario_loads():
    from simulator.paths import PROJECT_ROOT

    files = sorted((PROJECT_ROOT / "scenarios").rglob("*.yaml"))
    files = [f for f in files if "worlds" not in f.parts and "sweeps" not in f.parts and "checks" not in f.parts]
    assert files
    for path in files:
        load_scenario(path)


def test_several_problems_are_named_on_one_line_then_counted(tmp_path):
    body = "name: t\nduration_s: -3\nagents: 0\nlink: {uplink: {bandwidth_mbps: -5, loss: {model: bernoulli, rate: 2}}}\n"
    with pytest.raises(ConfigError) as info:
        load_scenario(write(tmp_path, body))
    message = str(info.value)
    assert "\n" not in message and message.count("bad.yaml") == 1
    assert message.endswith(
        "bad.yaml: duration_s must be in (0, 1e9] s, got -3; agents must be in [1, 1000000], got 0; "
        "link.uplink.bandwidth_mbps must be in [0.001, 1e6] Mbit/s, got -5 (and 1 more)"
    )
