"""The output-path rule: an existing path that slamsim did not write is refused and left untouched."""

import json
import os
from pathlib import Path

import pytest

from simulator.cli.main import main
from simulator.experiment.runner import run_scenario
from simulator.experiment.scenario import load_scenario
from simulator.experiment.sweep import load_sweep
from simulator.experiment.sweep_runner import run_sweep
from simulator.output_paths import (
    OutputPathError,
    Replace,
    check_results_root,
    check_run_folder_target,
    is_run_folder,
)
from simulator.paths import PROJECT_ROOT
from simulator.world.recording import check_link_targets

BASELINE = PROJECT_ROOT / "scenarios/link/baseline_2agents.yaml"


def short_scenario():
    return load_scenario(BASELINE, overrides={"duration_s": 2.0, "drain_s": 1.0})


def tree(path: Path) -> dict[str, bytes]:
    return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}


def test_a_file_at_out_is_refused_and_kept(tmp_path):
    target = tmp_path / "notes.txt"
    target.write_text("my notes")
    with pytest.raises(OutputPathError, match="exists and is a file, not a run folder"):
        run_scenario(short_scenario(), out_dir=target, replace=Replace.RUN_FOLDER)
    assert target.read_text() == "my notes"
    assert [p.name for p in tmp_path.iterdir()] == ["notes.txt"]  # no partial folder left beside it


def test_a_foreign_folder_is_refused_even_with_force(tmp_path):
    target = tmp_path / "important-folder"
    (target / "sub").mkdir(parents=True)
    (target / "thesis.tex").write_text("chapter 1")
    (target / "sub" / "data.csv").write_text("1,2,3")
    before = tree(target)
    for replace in (Replace.NOTHING, Replace.RUN_FOLDER):
        with pytest.raises(OutputPathError, match="not a slamsim run folder"):
            run_scenario(short_scenario(), out_dir=target, replace=replace)
    assert tree(target) == before


def test_a_folder_with_a_foreign_run_json_is_not_a_run_folder(tmp_path):
    target = tmp_path / "other-tool-run"
    target.mkdir()
    (target / "run.json").write_text(json.dumps({"status": "completed"}))
    assert not is_run_folder(target)
    with pytest.raises(OutputPathError, match="not a slamsim run folder"):
        run_scenario(short_scenario(), out_dir=target, replace=Replace.RUN_FOLDER)
    assert json.loads((target / "run.json").read_text()) == {"status": "completed"}


def test_devices_fifos_and_symlinks_are_refused(tmp_path):
    # /dev/null is only inspected: the check refuses before anything is created or moved
    with pytest.raises(OutputPathError, match="is a device"):
        check_run_folder_target(Path("/dev/null"), replace=Replace.RUN_FOLDER)
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(OutputPathError, match="is a special file"):
        run_scenario(short_scenario(), out_dir=fifo, replace=Replace.RUN_FOLDER)
    real = tmp_path / "real"
    real.mkdir()
    link = tmp_path / "link"
    link.symlink_to(real, target_is_directory=True)
    with pytest.raises(OutputPathError, match="is a symbolic link"):
        run_scenario(short_scenario(), out_dir=link, replace=Replace.RUN_FOLDER)
    assert link.is_symlink() and list(real.iterdir()) == []
    below_a_file = tmp_path / "pipe" / "run"
    with pytest.raises(OutputPathError, match="not a folder"):
        check_run_folder_target(below_a_file, replace=Replace.NOTHING)


def test_an_empty_folder_is_used_and_a_run_folder_needs_force(tmp_path):
    target = tmp_path / "empty"
    target.mkdir()
    first = run_scenario(short_scenario(), out_dir=target)
    assert is_run_folder(target) and first.status == "completed"
    with pytest.raises(OutputPathError, match="pass --force to replace it"):
        run_scenario(short_scenario(), out_dir=target)
    again = run_scenario(short_scenario(), out_dir=target, replace=Replace.RUN_FOLDER)
    assert again.metrics == first.metrics
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty"]  # no .old or .partial siblings


def test_cli_refuses_with_one_line_and_force_replaces(tmp_path, capsys):
    target = tmp_path / "r"
    target.mkdir()
    (target / "keep.txt").write_text("x")
    assert main(["run", str(BASELINE), "--out", str(target)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("slamsim run: error:") and "refusing to replace it" in err and "\n" not in err
    assert (target / "keep.txt").read_text() == "x"
    run_dir = tmp_path / "run"
    assert main(["run", str(BASELINE), "--out", str(run_dir)]) == 0
    assert main(["run", str(BASELINE), "--out", str(run_dir)]) == 2
    assert "--force" in capsys.readouterr().err
    assert main(["run", str(BASELINE), "--out", str(run_dir), "--force"]) == 0


def tiny_sweep(tmp_path: Path) -> Path:
    """A one-point link-only sweep of 2 s."""
    sweep_file = tmp_path / "s.yaml"
    sweep_file.write_text(
        f"name: tiny\nbase: {BASELINE}\nset: {{duration_s: 2, drain_s: 1}}\n"
        "axes: {link.uplink.bandwidth_mbps: [100]}\n"
    )
    return sweep_file


def test_sweep_refuses_a_foreign_folder(tmp_path):
    sweep_file = tiny_sweep(tmp_path)
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "a.txt").write_text("a")
    with pytest.raises(OutputPathError, match=r"without a slamsim sweep\.json"):
        run_sweep(load_sweep(sweep_file), out_dir=foreign)
    assert tree(foreign) == {"a.txt": b"a"}
    done = run_sweep(load_sweep(sweep_file), out_dir=tmp_path / "ok")
    assert done.executed == 1
    assert run_sweep(load_sweep(sweep_file), out_dir=tmp_path / "ok").skipped == 1  # its own folder: a resume


def test_figures_refuse_a_foreign_readme_or_folder(tmp_path, capsys):
    foreign = tmp_path / "paper"
    foreign.mkdir()
    (foreign / "README.md").write_text("# My paper\n")
    with pytest.raises(OutputPathError, match="was not written by `slamsim figures`"):
        check_results_root(foreign)
    assert main(["figures", str(foreign)]) == 2
    assert (foreign / "README.md").read_text() == "# My paper\n"
    assert sorted(p.name for p in foreign.iterdir()) == ["README.md"]
    other = tmp_path / "other"
    other.mkdir()
    (other / "x.png").write_bytes(b"png")
    with pytest.raises(OutputPathError, match="non-empty folder without slamsim results"):
        check_results_root(other)
    fresh = tmp_path / "fresh"
    assert main(["figures", str(fresh)]) == 0
    check_results_root(fresh)  # its own README: allowed again
    check_results_root(PROJECT_ROOT / "results")


def test_calibrate_refuses_a_file_it_did_not_write(tmp_path, capsys):
    config = tmp_path / "settings.json"
    config.write_text(json.dumps({"theme": "dark"}))
    assert main(["calibrate", "--out", str(config)]) == 2
    assert "not a calibration file written by slamsim" in capsys.readouterr().err
    assert json.loads(config.read_text()) == {"theme": "dark"}
    assert main(["calibrate", "--out", str(tmp_path)]) == 2
    assert "is a folder, not a calibration file" in capsys.readouterr().err


def test_record_links_only_over_its_own_links(tmp_path):
    out = tmp_path / "seqs"
    out.mkdir()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (out / "agent0").symlink_to(elsewhere, target_is_directory=True)
    with pytest.raises(Exception, match="link that slamsim did not make"):
        check_link_targets(out, [0])
    (out / "agent0").unlink()
    (out / "agent1").mkdir()
    with pytest.raises(Exception, match="exists and is not a link"):
        check_link_targets(out, [0, 1])
    afile = tmp_path / "afile"
    afile.write_text("")
    with pytest.raises(Exception, match="is not a folder"):
        check_link_targets(afile, [0])


def test_a_sweep_killed_before_its_sweep_json_resumes_but_a_users_lock_named_file_is_refused(tmp_path):
    """kill -9 between taking the lock and writing sweep.json leaves sweep.lock (one pid line) and maybe
    sweep.json's temporary: that folder is the sweep's own. A sweep.lock with other text is not."""
    sweep_file = tiny_sweep(tmp_path)
    killed = tmp_path / "killed"
    killed.mkdir()
    (killed / "sweep.lock").write_text("4242\n")
    (killed / ".sweep.json.tmp-host-4242").write_text('{"name": ')
    assert run_sweep(load_sweep(sweep_file), out_dir=killed).executed == 1
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "sweep.lock").write_text("my notes\n")
    with pytest.raises(OutputPathError, match=r"without a slamsim sweep\.json"):
        run_sweep(load_sweep(sweep_file), out_dir=foreign)
    assert tree(foreign) == {"sweep.lock": b"my notes\n"}
