"""`slamsim vo`: writes a TUM trajectory that evo reads and a keyframe list; errors are one line."""

from evo.tools import file_interface

from simulator.cli.main import main


def test_vo_command_writes_trajectory_and_keyframes(shared_data, tmp_path, capsys):
    out = tmp_path / "run" / "trajectory.tum"
    assert main(["vo", str(shared_data / "tum" / "fr1_desk_9"), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "9 frames" in printed and "0 lost frames" in printed and "ms/frame" in printed
    traj = file_interface.read_tum_trajectory_file(str(out))
    assert len(traj.timestamps) == 9
    kf_lines = (tmp_path / "run" / "trajectory.keyframes.txt").read_text().splitlines()
    assert kf_lines[0].startswith("#") and len(kf_lines) >= 2


def test_vo_command_reports_bad_input_in_one_line(tmp_path, capsys):
    assert main(["vo", str(tmp_path / "missing")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("slamsim vo: error: sequence directory not found") and "\n" not in err
    assert main(["vo", str(tmp_path), "--window", "0"]) == 2
    assert "frontend.window_keyframes" in capsys.readouterr().err
