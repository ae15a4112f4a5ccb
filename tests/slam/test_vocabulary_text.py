"""DBoW2 text vocabularies (ORBvoc.txt layout): what `slamsim vocab train --out X.txt` writes for ORB-SLAM."""

import numpy as np
import pytest

from simulator.errors import DataError
from simulator.slam.vocabulary import load_vocabulary, train_vocabulary
from simulator.slam.vocabulary_text import read_dbow2_text, to_dbow2_text, write_dbow2_text


@pytest.fixture(scope="module")
def vocabulary():
    rng = np.random.default_rng(3)
    frames = [rng.integers(0, 256, (60, 32), dtype=np.uint8) for _ in range(8)]
    return train_vocabulary(frames, k=3, depth=3, seed=1), frames


def test_layout_header_nodes_and_no_trailing_newline(vocabulary):
    voc, _ = vocabulary
    text = to_dbow2_text(voc)
    lines = text.split("\n")
    assert lines[0] == "3 3 0 0"  # k L scoring (L1_NORM) weighting (TF_IDF)
    assert len(lines) == len(voc.parents)  # one line per node but the root
    assert not text.endswith("\n")
    fields = lines[1].split()
    assert len(fields) == 2 + 32 + 1 and fields[0] == "0" and fields[1] in ("0", "1")
    for node, line in enumerate(lines[1:], start=1):
        parent, leaf = int(line.split()[0]), line.split()[1] == "1"
        assert parent < node and leaf == (voc.node_word[node] >= 0)


def test_round_trip_gives_the_same_words(vocabulary, tmp_path):
    voc, frames = vocabulary
    path = write_dbow2_text(voc, tmp_path / "voc.txt")
    back = load_vocabulary(path)
    np.testing.assert_array_equal(back.parents, voc.parents)
    np.testing.assert_array_equal(back.descriptors, voc.descriptors)
    np.testing.assert_array_equal(back.word_nodes, voc.word_nodes)
    np.testing.assert_allclose(back.node_weights, voc.node_weights, rtol=1e-8)
    for f in frames:
        a, b = voc.transform(f), back.transform(f)
        np.testing.assert_array_equal(a.words, b.words)
        np.testing.assert_allclose(a.weights, b.weights, rtol=1e-7)


def test_bad_text_vocabulary_is_named(tmp_path):
    bad = tmp_path / "bad.txt"
    bad.write_text("10 6 0\n")
    with pytest.raises(DataError, match=r"bad.txt: line 1 must be 'k L scoring weighting'"):
        read_dbow2_text(bad)
    bad.write_text("10 6 0 0\n3 1 " + "0 " * 32 + "0.5")
    with pytest.raises(DataError, match="parent 3 is not an earlier node"):
        read_dbow2_text(bad)
