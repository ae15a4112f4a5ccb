"""DBoW2's text vocabulary format (ORB-SLAM's `ORBvoc.txt`): write a trained tree, read one back.

The layout `TemplatedVocabulary::loadFromTextFile` reads: a header line `k L scoring weighting` (DBoW2's
enums: scoring 0 = L1_NORM, weighting 0 = TF_IDF), then one line per node except the root, in node id
order: `parent is_leaf <32 descriptor bytes as decimal integers> weight`. A node's id is its line number
(the root is 0), so a parent always precedes its children. ORB-SLAM reads up to end-of-file and turns an
empty last line into a bogus node, so the file has no trailing newline.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from simulator.errors import DataError
from simulator.slam.vocabulary import DESCRIPTOR_BYTES, Vocabulary

L1_NORM, TF_IDF = 0, 0  # DBoW2 ScoringType / WeightingType


def to_dbow2_text(voc: Vocabulary) -> str:
    """The vocabulary as DBoW2 text (nodes must be numbered parents first, as `train_vocabulary` does)."""
    n = len(voc.parents)
    if n > 1 and np.any(voc.parents[1:] >= np.arange(1, n)):
        raise DataError("vocabulary nodes are not numbered parents first; cannot write DBoW2 text")
    is_leaf = voc.node_word >= 0
    lines = [f"{voc.k} {voc.depth} {L1_NORM} {TF_IDF}"]
    for node in range(1, n):
        desc = " ".join(str(int(b)) for b in voc.descriptors[node])
        lines.append(f"{voc.parents[node]} {int(is_leaf[node])} {desc} {voc.node_weights[node]:.9g}")
    return "\n".join(lines)


def write_dbow2_text(voc: Vocabulary, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(to_dbow2_text(voc))
    return path


def read_dbow2_text(path: str | Path) -> Vocabulary:
    """Read a DBoW2 text vocabulary (ORBvoc.txt layout)."""
    path = Path(path)
    try:
        lines = path.read_text().split("\n")
    except OSError as exc:
        raise DataError(f"{path}: cannot read vocabulary: {exc}") from exc
    head = lines[0].split()
    if len(head) != 4:
        raise DataError(f"{path}: line 1 must be 'k L scoring weighting', got {lines[0]!r}")
    k, depth = int(head[0]), int(head[1])
    body = [ln.split() for ln in lines[1:] if ln.strip()]
    n = len(body) + 1
    parents = np.zeros(n, np.int32)
    leaf = np.zeros(n, bool)
    desc = np.zeros((n, DESCRIPTOR_BYTES), np.uint8)
    weights = np.zeros(n)
    for node, fields in enumerate(body, start=1):
        if len(fields) != DESCRIPTOR_BYTES + 3:
            raise DataError(f"{path}: line {node + 1} has {len(fields)} fields, expected {DESCRIPTOR_BYTES + 3}")
        parents[node], leaf[node] = int(fields[0]), fields[1] == "1"
        if not 0 <= parents[node] < node:
            raise DataError(f"{path}: line {node + 1}: parent {parents[node]} is not an earlier node")
        desc[node] = np.array(fields[2 : 2 + DESCRIPTOR_BYTES], dtype=np.int64).astype(np.uint8)
        weights[node] = float(fields[-1])
    return Vocabulary(desc, parents, weights, np.flatnonzero(leaf).astype(np.int32), k, depth, source=str(path))
