"""The bag-of-words vocabulary of a SLAM run: the configured one, or one trained on the run's own
sequences (every `VOCABULARY_FRAME_STRIDE`-th frame) and cached.

The trained tree is cached by its descriptors (slam.vocabulary.train_or_load_cached), which takes
reading the frames and running ORB on them: seconds per run. So the run also keeps an index from
what the training depends on (each sequence's identity, the stride, branching, depth, seed, ORB
settings, OpenCV's version and the training code) to the tree, and a warm run reads only the tree.
A sequence's identity is its frame-cache manifest digest (content-addressed, rendered frames), or
for a real sequence its path and the size and modification time of every image listed.
"""

import hashlib
import json
import logging
import os
from pathlib import Path

from simulator.errors import DataError
from simulator.paths import cache_dir
from simulator.slam import vocabulary as vocabulary_module
from simulator.slam.vocabulary import Vocabulary, configured_vocabulary, train_from_images
from simulator.system.config import SystemSpec
from simulator.world.cache import MANIFEST

log = logging.getLogger(__name__)

VOCABULARY_FRAME_STRIDE = 10  # train the default vocabulary on every 10th frame of the run's sequences
ORB_FEATURES = 1000  # per training frame (train_from_images' default)


def sequence_identity(directory: Path) -> str:
    """What a sequence's frames are: the frame cache's content digest, or a listing of the files."""
    manifest = directory / MANIFEST
    if manifest.is_file():
        try:
            digest = json.loads(manifest.read_text()).get("digest")
        except (OSError, ValueError):
            digest = None
        if isinstance(digest, str):
            return f"cache:{digest}"
    listing = hashlib.sha256(str(directory.resolve()).encode())
    for sub in ("rgb.txt", "rgb"):
        path = directory / sub
        for file in sorted(path.iterdir()) if path.is_dir() else [path]:
            if file.is_file():
                stat = file.stat()
                listing.update(f"{file.name} {stat.st_size} {stat.st_mtime_ns}\n".encode())
    return f"files:{listing.hexdigest()}"


def training_inputs(spec: SystemSpec, dirs: list[Path]) -> dict[str, object]:
    import cv2

    source = spec.backend.vocabulary
    code = hashlib.sha256(Path(vocabulary_module.__file__).read_bytes()).hexdigest()
    return {
        "sequences": [sequence_identity(Path(d)) for d in dirs],
        "stride": VOCABULARY_FRAME_STRIDE,
        "branching": source.branching,
        "depth": source.depth,
        "seed": spec.seed,
        "orb_features": ORB_FEATURES,
        "opencv": cv2.__version__,
        "code": code,
    }


def _index_path(inputs: dict[str, object]) -> Path:
    key = hashlib.sha256(json.dumps(inputs, sort_keys=True).encode()).hexdigest()[:24]
    return cache_dir() / "vocabulary" / "by_inputs" / f"{key}.json"


def run_vocabulary(spec: SystemSpec, dirs: list[Path]) -> Vocabulary:
    source = spec.backend.vocabulary
    if source.dbow2_path is not None or source.trained_path is not None:
        return configured_vocabulary(source.dbow2_path, source.trained_path)
    inputs = training_inputs(spec, dirs)
    index = _index_path(inputs)
    try:
        tree = Path(json.loads(index.read_text())["tree"])
        vocabulary = Vocabulary.load(tree)
        log.info("vocabulary %s (cached for these inputs, %d words)", tree, vocabulary.n_words)
        return vocabulary
    except (OSError, ValueError, KeyError, TypeError, DataError):
        pass  # no index yet, or its tree is gone: train (or find the tree by its descriptors)
    vocabulary, tree, cached = _train(spec, dirs)
    log.info("vocabulary %s (%s, %d words)", tree, "cached" if cached else "trained", vocabulary.n_words)
    index.parent.mkdir(parents=True, exist_ok=True)
    tmp = index.with_name(f".{index.name}.{os.getpid()}")
    tmp.write_text(json.dumps({"tree": str(tree), "inputs": inputs}, indent=1, sort_keys=True))
    tmp.replace(index)
    return vocabulary


def _train(spec: SystemSpec, dirs: list[Path]) -> tuple[Vocabulary, Path, bool]:
    from simulator.slam.features import to_gray
    from simulator.world.sequences import open_sequence

    source = spec.backend.vocabulary
    images = []
    for directory in dirs:
        seq = open_sequence(directory)  # the (left) images of either layout
        for i in range(0, len(seq), VOCABULARY_FRAME_STRIDE):
            images.append(to_gray(seq[i].rgb))
    return train_from_images(images, source.branching, source.depth, seed=spec.seed, n_features=ORB_FEATURES)
