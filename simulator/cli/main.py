"""`slamsim` entry point. Each subcommand lives in `simulator/cli/cmd_<name>.py` with
`register(subparsers)`; the library does the work, this layer only parses and reports.

A command module imports only what its parser needs at the top; the library (OpenCV, GTSAM, pybullet,
Dask, matplotlib, pandas ...) is imported in its handler, so that `--help` and a link-only run start
in a fraction of a second (tests/test_startup.py)."""

import argparse
import importlib
import logging
import sys
from collections.abc import Sequence

from simulator.errors import SlamsimError

SUBCOMMANDS = ["run", "record", "vo", "vocab", "calibrate", "sweep", "figures", "check"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="slamsim", description=__doc__)
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", required=True)
    for name in SUBCOMMANDS:
        importlib.import_module(f"simulator.cli.cmd_{name}").register(sub)  # a missing one is an error
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.WARNING, format="%(levelname)s %(name)s: %(message)s"
    )
    try:
        return int(args.handler(args) or 0)
    except SlamsimError as exc:
        print(f"slamsim {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("slamsim: interrupted", file=sys.stderr)
        return 130
