"""A run's trained vocabulary is found by what it depends on: a warm run reads no frames for it."""

import pytest

import simulator.system.run_vocabulary as rv
from simulator.experiment.scenario import load_scenario
from simulator.paths import PROJECT_ROOT

TUM = PROJECT_ROOT / "scenarios/tum/fr1_rpy_cloud.yaml"
TRAINED = {"backend.vocabulary": {"branching": 4, "depth": 3}}  # trained on the run's frames, small


def test_the_second_run_loads_the_tree_without_reading_frames(tmp_path, monkeypatch):
    monkeypatch.setenv("SLAMSIM_CACHE", str(tmp_path))
    spec = load_scenario(TUM, overrides=TRAINED)
    dirs = list(spec.tum.sequences)
    trained = rv.run_vocabulary(spec, dirs)

    def no_training(*_args):
        raise AssertionError("trained again")

    monkeypatch.setattr(rv, "_train", no_training)
    again = rv.run_vocabulary(spec, dirs)
    assert again.n_words == trained.n_words and (again.descriptors == trained.descriptors).all()
    with pytest.raises(AssertionError, match="trained again"):  # another seed is another vocabulary
        rv.run_vocabulary(load_scenario(TUM, overrides=TRAINED, seed=spec.seed + 1), dirs)


def test_a_sequence_is_identified_by_its_files(tmp_path):
    seq = tmp_path / "seq"
    (seq / "rgb").mkdir(parents=True)
    (seq / "rgb.txt").write_text("# rgb\n")
    (seq / "rgb" / "1.png").write_bytes(b"a")
    first = rv.sequence_identity(seq)
    assert rv.sequence_identity(seq) == first
    (seq / "rgb" / "1.png").write_bytes(b"ab")
    assert rv.sequence_identity(seq) != first
    (seq / "manifest.json").write_text('{"digest": "d1"}')  # a frame-cache entry: its content digest
    assert rv.sequence_identity(seq) == "cache:d1"
