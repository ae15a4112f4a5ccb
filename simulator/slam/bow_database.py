"""Inverted-index image database over BoW vectors (DBoW2's TemplatedDatabase with L1 scoring).

For each word the index keeps the entries holding it and their weights (growable typed arrays, so an
insert is O(words of the entry)). A query scores only the entries sharing a word with it, accumulating
DBoW2's L1 term |q - d| - |q| - |d| over common words; score = -sum / 2, in [0, 1]. With the positive
weights of tf-idf vectors the term is -2 min(q, d), which is what is summed.
"""

from array import array
from dataclasses import dataclass

import numpy as np

from simulator.slam.vocabulary import BowVector


@dataclass(frozen=True)
class QueryResult:
    entries: np.ndarray  # (M,) int entry ids, best first
    scores: np.ndarray  # (M,) float64
    postings_visited: int  # inverted-index postings read (cost-model work)


class BowDatabase:
    """Entries are numbered 0, 1, ... in insertion order."""

    def __init__(self, n_words: int) -> None:
        self.n_words = int(n_words)
        self._ids: dict[int, array] = {}
        self._weights: dict[int, array] = {}
        self._vectors: list[BowVector] = []
        self._postings = 0

    def __len__(self) -> int:
        return len(self._vectors)

    def add(self, bow: BowVector) -> int:
        entry = len(self._vectors)
        for w, v in zip(bow.words.tolist(), bow.weights.tolist(), strict=True):
            ids = self._ids.get(w)
            if ids is None:
                ids = self._ids[w] = array("i")
                self._weights[w] = array("d")
            ids.append(entry)
            self._weights[w].append(v)
        self._postings += len(bow)
        self._vectors.append(bow)
        return entry

    def vector(self, entry: int) -> BowVector:
        return self._vectors[entry]

    def query(self, bow: BowVector, allowed: np.ndarray | None = None, max_results: int = 0) -> QueryResult:
        """Score every entry sharing a word with `bow`. `allowed` (bool over entries) masks the result;
        `max_results` > 0 keeps the best ones. Entries without a common word are not returned."""
        index, weights = self._ids, self._weights
        present = [(w, q) for w, q in zip(bow.words.tolist(), bow.weights.tolist(), strict=True) if w in index]
        if not present:
            return QueryResult(np.zeros(0, np.int64), np.zeros(0), 0)
        lens = [len(index[w]) for w, _ in present]
        q_parts = [q for _, q in present]
        # One C-level copy of all postings of the query's words.
        ids_all = np.frombuffer(b"".join([index[w] for w, _ in present]), dtype=np.int32)
        d = np.frombuffer(b"".join([weights[w] for w, _ in present]), dtype=np.float64)
        q = np.repeat(np.asarray(q_parts), lens)
        # DBoW2's term |q - d| - |q| - |d| equals -2 min(q, d) for the positive weights of tf-idf vectors.
        acc = np.bincount(ids_all, weights=np.minimum(q, d), minlength=len(self))
        touched = acc > 0
        if allowed is not None:
            touched &= allowed[: len(touched)]
        entries = np.nonzero(touched)[0]
        scores = acc[entries]
        order = np.argsort(-scores, kind="stable")
        if max_results > 0:
            order = order[:max_results]
        return QueryResult(entries[order], scores[order], len(ids_all))

    def nbytes(self) -> int:
        index = sum(a.itemsize * len(a) for a in self._ids.values())
        index += sum(a.itemsize * len(a) for a in self._weights.values())
        vectors = sum(v.words.nbytes + v.weights.nbytes for v in self._vectors)
        return int(index + vectors)
