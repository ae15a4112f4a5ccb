"""`slamsim vocab train SEQUENCE_DIR... [--out PATH]`: train a binary vocabulary tree (k-majority over ORB
descriptors) from recorded TUM-layout sequences, cached under `.cache/vocabulary/`;
`slamsim vocab info PATH`: describe a trained tree (.npz) or a DBoW2 vocabulary file. `--out X.txt` writes
DBoW2's text format (ORB-SLAM's ORBvoc.txt layout) instead of the .npz tree."""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("vocab", help="train or inspect bag-of-words vocabularies")
    sub = parser.add_subparsers(dest="vocab_command", required=True)
    train = sub.add_parser("train", help="train a vocabulary tree from TUM-layout sequences (cached)")
    train.add_argument("sequences", type=Path, nargs="+", help="TUM-layout sequence directories")
    train.add_argument("--out", type=Path, default=None, help="also write the tree to PATH (.npz; .txt: DBoW2 text)")
    train.add_argument("--k", type=int, default=10, help="branching factor (default 10)")
    train.add_argument("--depth", type=int, default=5, help="levels L (default 5: up to k^L words)")
    train.add_argument("--every", type=int, default=5, help="use every N-th frame (default 5)")
    train.add_argument("--features", type=int, default=1000, help="ORB features per frame (default 1000)")
    train.add_argument("--seed", type=int, default=0, help="k-means++ seed")
    train.set_defaults(handler=run_train)
    info = sub.add_parser("info", help="describe a vocabulary file")
    info.add_argument("path", type=Path)
    info.set_defaults(handler=run_info)


def run_train(args: argparse.Namespace) -> int:
    import cv2

    from simulator.errors import ConfigError
    from simulator.slam.vocabulary import train_from_images
    from simulator.world.tum import TumSequence

    if args.every < 1 or args.k < 2 or args.depth < 1:
        raise ConfigError(f"need --every >= 1, --k >= 2, --depth >= 1; got {args.every}, {args.k}, {args.depth}")
    images = []
    for directory in args.sequences:
        seq = TumSequence(directory)
        for i in range(0, len(seq), args.every):
            images.append(cv2.cvtColor(seq[i].rgb, cv2.COLOR_RGB2GRAY))
    voc, path, cached = train_from_images(images, args.k, args.depth, args.seed, args.features)
    print(
        f"vocabulary: {voc.n_words} words (k={voc.k}, L={voc.depth}) from {len(images)} frames, "
        f"{'cached' if cached else 'trained'}: {path}"
    )
    if args.out is not None and args.out.suffix == ".txt":
        from simulator.slam.vocabulary_text import write_dbow2_text

        write_dbow2_text(voc, args.out)
        print(f"written as DBoW2 text to {args.out}")
    elif args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(path, args.out)
        print(f"copied to {args.out}")
    return 0


def run_info(args: argparse.Namespace) -> int:
    from simulator.slam.vocabulary import load_vocabulary

    voc = load_vocabulary(args.path)
    print(
        f"{args.path}: {voc.n_words} words, k={voc.k}, L={voc.depth}, {len(voc.parents)} nodes, "
        f"{int((voc.word_weights > 0).sum())} with positive idf"
    )
    return 0
