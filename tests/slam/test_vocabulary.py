"""DBoW2 loader on Kimera's test vocabulary, tf-idf / L1 scoring, the trained tree and its cache."""

import gzip
from pathlib import Path

import cv2
import numpy as np
import pytest

from simulator.errors import DataError
from simulator.slam.bow_database import BowDatabase
from simulator.slam.vocabulary import (
    Vocabulary,
    l1_score,
    load_dbow2,
    orb_descriptors,
    train_or_load_cached,
    train_vocabulary,
)


@pytest.fixture(scope="module")
def small_voc(shared_data) -> Vocabulary:
    return load_dbow2(shared_data / "vocabulary/small_voc.yml.gz")


@pytest.fixture(scope="module")
def euroc_descriptors(shared_data) -> list[np.ndarray]:
    # ORB as Kimera's testLCDParameters.yaml: 500 features, scale 1.2, 8 levels, edge 31, FAST 20.
    orb = cv2.ORB_create(500, 1.2, 8, 31, 0, 2, cv2.ORB_HARRIS_SCORE, 31, 20)
    out = []
    for i in range(4):
        img = cv2.imread(str(shared_data / f"vocabulary/left_img_{i}.png"), cv2.IMREAD_GRAYSCALE)
        out.append(orb.detectAndCompute(img, None)[1])
    return out


@pytest.fixture(scope="module")
def tum_descriptors(shared_data) -> list[np.ndarray]:
    paths = sorted((shared_data / "tum/fr1_rpy_100/rgb").glob("*.png"))[::5]
    return [orb_descriptors(cv2.imread(str(p), cv2.IMREAD_GRAYSCALE), 500)[1] for p in paths]


def test_dbow2_loader_reads_692_words(small_voc):
    assert small_voc.n_words == 692
    assert (small_voc.k, small_voc.depth) == (9, 3)
    assert len(small_voc.parents) == 782  # 781 nodes + root
    # leaves only are words, and idf weights are positive for most of them
    assert np.all(small_voc.children[small_voc.word_nodes, 0] == -1)
    assert np.count_nonzero(small_voc.word_weights > 0) > 600


def test_transform_gives_l1_normalised_tfidf(small_voc, euroc_descriptors):
    bow = small_voc.transform(euroc_descriptors[0])
    assert np.all(np.diff(bow.words) > 0)
    assert bow.weights.sum() == pytest.approx(1.0)
    assert np.all(bow.weights > 0)
    assert l1_score(bow, bow) == pytest.approx(1.0)


def test_euroc_pairs_score_as_kimera_expects(small_voc, euroc_descriptors):
    bows = [small_voc.transform(d) for d in euroc_descriptors]
    s = np.array([[l1_score(a, b) for b in bows] for a in bows])
    np.testing.assert_allclose(s, s.T)
    assert np.all((s >= 0) & (s <= 1 + 1e-12))
    # Kimera's LCD test pairs frame 0 with 1 and 2 with 3 as loops; its thresholds (alpha = 0, NSS off)
    # accept any positive score. The true pairs must also beat every cross pair.
    cross = max(s[0, 2], s[0, 3], s[1, 2], s[1, 3])
    assert s[0, 1] > 0.4 and s[2, 3] > 0.4
    assert min(s[0, 1], s[2, 3]) > cross + 0.1


def test_database_query_matches_pairwise_l1(small_voc, euroc_descriptors):
    bows = [small_voc.transform(d) for d in euroc_descriptors]
    db = BowDatabase(small_voc.n_words)
    for b in bows:
        db.add(b)
    res = db.query(bows[1])
    assert res.entries[0] == 1 and res.scores[0] == pytest.approx(1.0)
    by_entry = dict(zip(res.entries.tolist(), res.scores.tolist(), strict=True))
    for j in range(4):
        assert by_entry[j] == pytest.approx(l1_score(bows[1], bows[j]), abs=1e-12)
    masked = db.query(bows[1], allowed=np.array([True, False, True, True]), max_results=2)
    assert 1 not in masked.entries.tolist() and len(masked.entries) == 2
    assert db.nbytes() > 0


def test_trained_tree_round_trips_through_cache(tum_descriptors, tmp_path):
    voc, path, cached = train_or_load_cached(tum_descriptors, k=6, depth=3, seed=3, cache_root=tmp_path)
    assert not cached and path.parent == tmp_path / "vocabulary" and path.is_file()
    again, path2, cached2 = train_or_load_cached(tum_descriptors, k=6, depth=3, seed=3, cache_root=tmp_path)
    assert cached2 and path2 == path
    np.testing.assert_array_equal(again.descriptors, voc.descriptors)
    np.testing.assert_array_equal(again.word_weights, voc.word_weights)
    b1, b2 = voc.transform(tum_descriptors[0]), again.transform(tum_descriptors[0])
    np.testing.assert_array_equal(b1.words, b2.words)
    assert 6 < voc.n_words <= 6**3
    # consecutive frames score higher than distant ones
    bows = [voc.transform(d) for d in tum_descriptors]
    assert l1_score(bows[0], bows[1]) > l1_score(bows[0], bows[-1])


def test_training_is_deterministic(tum_descriptors):
    a = train_vocabulary(tum_descriptors[:6], k=5, depth=2, seed=1)
    b = train_vocabulary(tum_descriptors[:6], k=5, depth=2, seed=1)
    np.testing.assert_array_equal(a.descriptors, b.descriptors)


def test_bad_vocabulary_files(tmp_path: Path):
    with pytest.raises(DataError, match="not found"):
        load_dbow2(tmp_path / "missing.yml.gz")
    bad = tmp_path / "bad.yml.gz"
    with gzip.open(bad, "wt") as f:
        f.write("%YAML:1.0\n---\nsomething: 1\n")
    with pytest.raises(DataError, match="no 'vocabulary' node"):
        load_dbow2(bad)
    (tmp_path / "x.npz").write_bytes(b"junk")
    with pytest.raises(DataError, match="not a slamsim vocabulary"):
        Vocabulary.load(tmp_path / "x.npz")


def test_descend_levels(small_voc, euroc_descriptors):
    d = euroc_descriptors[0]
    words, root = small_voc.descend(d, 0)
    assert np.all(root == 0)
    _, lvl1 = small_voc.descend(d, 1)
    assert set(np.unique(lvl1)) <= set(range(1, 10))  # the 9 children of the root
    _, deep = small_voc.descend(d, 7)  # deeper than the tree: the leaves
    np.testing.assert_array_equal(small_voc.node_word[deep], words)
