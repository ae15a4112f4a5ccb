"""One rule for every path a user's file names."""

from simulator.paths import PROJECT_ROOT, resolve_input_path


def test_input_paths_resolve_beside_the_file_else_under_the_project(tmp_path):
    (tmp_path / "traces").mkdir()
    (tmp_path / "traces" / "up.txt").write_text("1\n")
    assert resolve_input_path(tmp_path / "x.txt", base_dir=PROJECT_ROOT) == tmp_path / "x.txt"  # absolute: as is
    assert resolve_input_path("traces/up.txt", base_dir=tmp_path) == tmp_path / "traces" / "up.txt"
    assert resolve_input_path("scenarios/basic_2agents.yaml", base_dir=tmp_path) == (
        PROJECT_ROOT / "scenarios" / "basic_2agents.yaml"
    )
    assert resolve_input_path("traces/up.txt") == PROJECT_ROOT / "traces" / "up.txt"
