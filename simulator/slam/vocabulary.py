"""Binary vocabulary tree for ORB descriptors (DBoW2's model): tf-idf weights, L1-normalised BoW vectors.

Two sources: a DBoW2 vocabulary file (OpenCV FileStorage YAML, optionally gzip, e.g. ORB-SLAM's or
Kimera's) via `load_dbow2`, or a tree trained here by hierarchical k-majority clustering (k-medians under
the Hamming distance, k-means++ seeding) over descriptors of recorded frames, via `train_vocabulary`,
saved as `.npz` and cached under `cache_dir()/vocabulary/` keyed by a hash of its inputs.

`transform` follows DBoW2's `TemplatedVocabulary::transform` with TF_IDF weighting and L1 scoring: each
descriptor descends from the root to the child at the smallest Hamming distance (first on ties) until a
leaf (word); the vector sums the word's idf per occurrence and is normalised to unit L1 norm.
"""

import hashlib
import logging
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from simulator.errors import CacheError, DataError
from simulator.paths import cache_dir
from simulator.rng import component_rng

logger = logging.getLogger(__name__)

DESCRIPTOR_BYTES = 32  # ORB


@dataclass(frozen=True)
class BowVector:
    """Sparse BoW vector: sorted word ids and their L1-normalised weights."""

    words: np.ndarray  # (M,) int32, sorted, unique
    weights: np.ndarray  # (M,) float64

    def __len__(self) -> int:
        return len(self.words)


def l1_score(a: BowVector, b: BowVector) -> float:
    """DBoW2's L1Scoring::score: -1/2 * sum over common words of (|a - b| - |a| - |b|), in [0, 1]."""
    _, ia, ib = np.intersect1d(a.words, b.words, assume_unique=True, return_indices=True)
    va, vb = a.weights[ia], b.weights[ib]
    return float(-0.5 * np.sum(np.abs(va - vb) - np.abs(va) - np.abs(vb)))


def hamming(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamming distances between (..., 32) uint8 descriptor arrays (broadcasting)."""
    return np.bitwise_count(np.bitwise_xor(a, b)).sum(axis=-1, dtype=np.int32)


class Vocabulary:
    """A vocabulary tree. Node 0 is the root; `parents[i]` is node i's parent; leaves are words."""

    def __init__(
        self,
        descriptors: np.ndarray,
        parents: np.ndarray,
        node_weights: np.ndarray,
        word_nodes: np.ndarray,
        k: int,
        depth: int,
        source: str = "",
    ) -> None:
        n = len(parents)
        if descriptors.shape != (n, DESCRIPTOR_BYTES) or descriptors.dtype != np.uint8:
            raise DataError(
                f"vocabulary descriptors must be ({n}, 32) uint8, got {descriptors.shape} {descriptors.dtype}"
            )
        self.descriptors = np.ascontiguousarray(descriptors)
        self.parents = np.asarray(parents, dtype=np.int32)
        self.node_weights = np.asarray(node_weights, dtype=np.float64)
        self.word_nodes = np.asarray(word_nodes, dtype=np.int32)  # word id -> node id
        self.k = int(k)
        self.depth = int(depth)
        self.source = source
        self.node_word = np.full(n, -1, dtype=np.int32)
        self.node_word[self.word_nodes] = np.arange(len(self.word_nodes), dtype=np.int32)
        counts = np.bincount(self.parents[1:], minlength=n)
        width = max(1, int(counts.max()) if n > 1 else 1)
        self.children = np.full((n, width), -1, dtype=np.int32)
        fill = np.zeros(n, dtype=np.int32)
        for node in range(1, n):  # file order = DBoW2's children order (ties go to the first)
            p = self.parents[node]
            self.children[p, fill[p]] = node
            fill[p] += 1
        self.word_weights = self.node_weights[self.word_nodes]
        self._levels = self._max_levels()

    def _max_levels(self) -> int:
        level = np.zeros(len(self.parents), dtype=np.int32)
        for node in range(1, len(self.parents)):
            level[node] = level[self.parents[node]] + 1
        return int(level.max()) if len(level) > 1 else 0

    @property
    def n_words(self) -> int:
        return len(self.word_nodes)

    def descend(self, descriptors: np.ndarray, level: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Greedy descent of each descriptor: (word ids (N,), node reached at `level` (N,)). The level-`level`
        node (root = 0) groups descriptors for BoW-guided matching, as DBoW2's FeatureVector (levelsup)."""
        desc = np.ascontiguousarray(descriptors, dtype=np.uint8).reshape(-1, DESCRIPTOR_BYTES)
        node = np.zeros(len(desc), dtype=np.int32)
        at_level: np.ndarray | None = node if level <= 0 else None
        rows = np.arange(len(desc))
        for step in range(self._levels):
            ch = self.children[node]  # (N, width)
            valid = ch >= 0
            if not valid.any():
                break
            dist = hamming(desc[:, None, :], self.descriptors[np.maximum(ch, 0)])
            dist = np.where(valid, dist, np.iinfo(np.int32).max)
            best = ch[rows, np.argmin(dist, axis=1)]
            node = np.where(valid[:, 0], best, node)
            if step + 1 == level:
                at_level = node
        if at_level is None:  # the tree is shallower than `level`: the leaves group the descriptors
            at_level = node
        words = self.node_word[node]
        if np.any(words < 0):
            raise DataError("vocabulary tree has an inner node without children that is not a word")
        return words, at_level

    def words_of(self, descriptors: np.ndarray) -> np.ndarray:
        """The word id of each descriptor (N,) by greedy descent."""
        return self.descend(descriptors)[0]

    def bow_from_words(self, words: np.ndarray) -> BowVector:
        """L1-normalised tf-idf vector of a bag of word ids."""
        w = self.word_weights[words]
        keep = w > 0  # DBoW2 adds a word only if its weight is positive
        ids, inv = np.unique(words[keep], return_inverse=True)
        vals = np.bincount(inv, weights=w[keep], minlength=len(ids))
        total = np.abs(vals).sum()
        if total > 0:
            vals = vals / total
        return BowVector(ids.astype(np.int32), vals)

    def transform(self, descriptors: np.ndarray) -> BowVector:
        """Descriptors (N, 32) -> L1-normalised tf-idf BoW vector."""
        if len(descriptors) == 0:
            return BowVector(np.zeros(0, np.int32), np.zeros(0))
        return self.bow_from_words(self.words_of(descriptors))

    def transform_with_nodes(self, descriptors: np.ndarray, level: int) -> tuple[BowVector, np.ndarray]:
        """The BoW vector and each descriptor's node at `level` (for BoW-guided matching)."""
        if len(descriptors) == 0:
            return BowVector(np.zeros(0, np.int32), np.zeros(0)), np.zeros(0, np.int32)
        words, nodes = self.descend(descriptors, level)
        return self.bow_from_words(words), nodes

    def nbytes(self) -> int:
        return int(self.descriptors.nbytes + self.parents.nbytes + self.node_weights.nbytes + self.children.nbytes)

    # ------------------------------------------------------------------------------ persistence
    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez_compressed(
            tmp,
            descriptors=self.descriptors,
            parents=self.parents,
            node_weights=self.node_weights,
            word_nodes=self.word_nodes,
            k=self.k,
            depth=self.depth,
        )
        tmp.replace(path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> "Vocabulary":
        path = Path(path)
        try:
            with np.load(path) as z:
                return cls(
                    z["descriptors"],
                    z["parents"],
                    z["node_weights"],
                    z["word_nodes"],
                    int(z["k"]),
                    int(z["depth"]),
                    source=str(path),
                )
        except (OSError, KeyError, ValueError) as exc:
            raise DataError(f"{path}: not a slamsim vocabulary: {exc}") from exc


def load_dbow2(path: str | Path) -> Vocabulary:
    """Read a DBoW2 vocabulary saved with OpenCV FileStorage (YAML or XML, optionally .gz)."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: vocabulary file not found")
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    try:
        if not fs.isOpened():
            raise DataError(f"{path}: cannot open as OpenCV FileStorage")
        voc = fs.getNode("vocabulary")
        if voc.empty():
            raise DataError(f"{path}: no 'vocabulary' node")
        k, depth = int(voc.getNode("k").real()), int(voc.getNode("L").real())
        scoring, weighting = int(voc.getNode("scoringType").real()), int(voc.getNode("weightingType").real())
        if scoring != 0 or weighting != 0:
            logger.warning(
                "%s: scoringType %d / weightingType %d; slamsim scores with L1 over tf-idf", path, scoring, weighting
            )
        nodes, words = voc.getNode("nodes"), voc.getNode("words")
        n = nodes.size() + 1
        desc = np.zeros((n, DESCRIPTOR_BYTES), dtype=np.uint8)
        parents = np.zeros(n, dtype=np.int32)
        weights = np.zeros(n, dtype=np.float64)
        order = []
        for i in range(nodes.size()):
            nd = nodes.at(i)
            nid = int(nd.getNode("nodeId").real())
            if not 0 < nid < n:
                raise DataError(f"{path}: nodeId {nid} out of range 1..{n - 1}")
            values = nd.getNode("descriptor").string().split()
            if len(values) != DESCRIPTOR_BYTES:
                raise DataError(f"{path}: node {nid} descriptor has {len(values)} bytes, expected 32 (ORB)")
            desc[nid] = np.array(values, dtype=np.int64).astype(np.uint8)
            parents[nid] = int(nd.getNode("parentId").real())
            weights[nid] = nd.getNode("weight").real()
            order.append(nid)
        word_nodes = np.zeros(words.size(), dtype=np.int32)
        for i in range(words.size()):
            wd = words.at(i)
            word_nodes[int(wd.getNode("wordId").real())] = int(wd.getNode("nodeId").real())
    except cv2.error as exc:
        raise DataError(f"{path}: malformed DBoW2 vocabulary: {exc}") from exc
    finally:
        fs.release()
    if order != sorted(order):
        # Children order must follow the file; renumbering is not needed for DBoW2-written files.
        logger.debug("%s: nodes not in id order", path)
    logger.info("loaded DBoW2 vocabulary %s: k=%d L=%d, %d words", path, k, depth, len(word_nodes))
    return Vocabulary(desc, parents, weights, word_nodes, k, depth, source=str(path))


# ---------------------------------------------------------------------------------- training
def _majority(bits: np.ndarray) -> np.ndarray:
    """Bitwise majority of unpacked descriptors (n, 256) -> packed (32,). DBoW2's FORB::meanValue."""
    return np.packbits(bits.mean(axis=0, dtype=np.float64) >= 0.5)


def _nearest(desc: np.ndarray, centres: np.ndarray, chunk: int = 65536) -> np.ndarray:
    """Index of the nearest centre (Hamming, first on ties) of each descriptor, in bounded memory."""
    out = np.empty(len(desc), dtype=np.int64)
    for s in range(0, len(desc), chunk):
        out[s : s + chunk] = np.argmin(hamming(desc[s : s + chunk, None, :], centres[None, :, :]), axis=1)
    return out


def _kmajority(desc: np.ndarray, k: int, rng: np.random.Generator, iterations: int) -> list[np.ndarray]:
    """Cluster (n, 32) descriptors into at most k groups; returns the member index arrays."""
    n = len(desc)
    if n <= k:
        return [np.array([i]) for i in range(n)]
    # k-means++ seeding
    centres = [desc[int(rng.integers(n))]]
    d2 = hamming(desc, centres[0]).astype(np.float64) ** 2
    while len(centres) < k:
        total = d2.sum()
        if total <= 0:
            break
        idx = int(rng.choice(n, p=d2 / total))
        centres.append(desc[idx])
        d2 = np.minimum(d2, hamming(desc, desc[idx]).astype(np.float64) ** 2)
    c = np.stack(centres)
    bits = np.unpackbits(desc, axis=1)
    labels = np.full(n, -1)
    for _ in range(iterations):
        new = _nearest(desc, c)
        if np.array_equal(new, labels):
            break
        labels = new
        c = np.stack([_majority(bits[labels == j]) if np.any(labels == j) else c[j] for j in range(len(c))])
    return [np.nonzero(labels == j)[0] for j in range(len(c)) if np.any(labels == j)]


def train_vocabulary(
    frames: list[np.ndarray], k: int = 10, depth: int = 4, seed: int = 0, iterations: int = 10
) -> Vocabulary:
    """Hierarchical k-majority tree over the descriptors of `frames` (one (N, 32) array per image), idf
    weights idf(w) = log(N_images / n_images_with_w), as DBoW2's create()."""
    frames = [np.ascontiguousarray(f, dtype=np.uint8).reshape(-1, DESCRIPTOR_BYTES) for f in frames]
    all_desc = np.concatenate(frames) if frames else np.zeros((0, DESCRIPTOR_BYTES), np.uint8)
    if len(all_desc) == 0:
        raise DataError("cannot train a vocabulary without descriptors")
    rng = component_rng(seed, "vocabulary", k, depth)
    node_desc = [np.zeros(DESCRIPTOR_BYTES, np.uint8)]
    parents = [0]
    leaves: list[int] = []
    frontier = [(0, np.arange(len(all_desc)), 0)]  # (node, member indices, level), breadth first
    while frontier:
        nxt = []
        for node, members, level in frontier:
            if level == depth or (len(members) <= 1 and node != 0):
                leaves.append(node)
                continue
            groups = _kmajority(all_desc[members], k, rng, iterations)
            bits = np.unpackbits(all_desc[members], axis=1)
            for g in groups:
                child = len(parents)
                parents.append(node)
                node_desc.append(_majority(bits[g]))
                nxt.append((child, members[g], level + 1))
        frontier = nxt
    leaves.sort()
    word_nodes = np.array(leaves, dtype=np.int32)
    voc = Vocabulary(np.stack(node_desc), np.array(parents), np.zeros(len(parents)), word_nodes, k, depth)
    # idf weights from image counts
    n_img = len(frames)
    counts = np.zeros(voc.n_words)
    for f in frames:
        if len(f):
            counts[np.unique(voc.words_of(f))] += 1
    idf = np.where(counts > 0, np.log(n_img / np.maximum(counts, 1)), 0.0)
    weights = np.zeros(len(parents))
    weights[word_nodes] = idf
    logger.info("trained vocabulary: k=%d L=%d, %d words from %d descriptors", k, depth, len(word_nodes), len(all_desc))
    return Vocabulary(voc.descriptors, voc.parents, weights, word_nodes, k, depth, source="trained")


def vocabulary_cache_key(frames: list[np.ndarray], k: int, depth: int, seed: int) -> str:
    h = hashlib.sha256(f"slamsim-voc-v1 k={k} L={depth} seed={seed} n={len(frames)}".encode())
    for f in frames:
        h.update(np.ascontiguousarray(f, dtype=np.uint8).tobytes())
        h.update(b"|")
    return h.hexdigest()[:24]


def train_or_load_cached(
    frames: list[np.ndarray], k: int = 10, depth: int = 4, seed: int = 0, cache_root: Path | None = None
) -> tuple[Vocabulary, Path, bool]:
    """Train (or reuse) the vocabulary of these frames; returns (vocabulary, cache path, was_cached)."""
    root = (cache_root or cache_dir()) / "vocabulary"
    path = root / f"{vocabulary_cache_key(frames, k, depth, seed)}.npz"
    if path.is_file():
        try:
            return Vocabulary.load(path), path, True
        except DataError as exc:
            logger.warning("rebuilding corrupt cached vocabulary %s: %s", path, exc)
            path.unlink(missing_ok=True)
    voc = train_vocabulary(frames, k, depth, seed)
    try:
        voc.save(path)
    except OSError as exc:
        raise CacheError(f"cannot write vocabulary cache {path}: {exc}") from exc
    return voc, path, False


def orb_descriptors(gray: np.ndarray, n_features: int = 1000) -> tuple[np.ndarray, np.ndarray]:
    """ORB keypoints (N, 2) float32 and descriptors (N, 32) uint8 of a grey image."""
    orb = cv2.ORB.create(nfeatures=n_features)
    kps, desc = orb.detectAndCompute(gray, None)
    if desc is None:
        return np.zeros((0, 2), np.float32), np.zeros((0, DESCRIPTOR_BYTES), np.uint8)
    return np.array([kp.pt for kp in kps], dtype=np.float32), desc


def load_vocabulary(path: str | Path) -> Vocabulary:
    """A trained tree (.npz), DBoW2 text (.txt, ORBvoc.txt's layout) or a DBoW2 FileStorage file (.yml,
    .yml.gz, .xml ...), by extension."""
    path = Path(path)
    if path.suffix == ".txt":
        from simulator.slam.vocabulary_text import read_dbow2_text

        return read_dbow2_text(path)
    return Vocabulary.load(path) if path.suffix == ".npz" else load_dbow2(path)


def train_from_images(
    images: list[np.ndarray],
    k: int = 10,
    depth: int = 4,
    seed: int = 0,
    n_features: int = 1000,
    cache_root: Path | None = None,
) -> tuple[Vocabulary, Path, bool]:
    """ORB descriptors of grey images -> cached trained vocabulary (see `train_or_load_cached`)."""
    frames = [orb_descriptors(img, n_features)[1] for img in images]
    return train_or_load_cached([f for f in frames if len(f)], k, depth, seed, cache_root)


def configured_vocabulary(dbow2_path: Path | None, trained_path: Path | None) -> Vocabulary:
    """The vocabulary a `VocabularySource` names (DBoW2 file or trained tree)."""
    if dbow2_path is not None:
        return load_dbow2(dbow2_path)
    if trained_path is not None:
        return Vocabulary.load(trained_path)
    raise DataError(
        "no vocabulary configured: give vocabulary.dbow2_path or vocabulary.trained_path "
        "(train one with `slamsim vocab train SEQUENCE_DIR... --out PATH`)"
    )
