"""`slamsim` entry point. Each subcommand lives in `simulator/cli/cmd_<name>.py` with
`register(subparsers)`; the library does the work, this layer only parses and reports."""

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
        module_name = f"simulator.cli.cmd_{name}"
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name != module_name:
                raise
            continue  # subcommand not built yet
        module.register(sub)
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
