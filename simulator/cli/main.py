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
from simulator.interrupts import Interrupted, terminate_like_interrupt

SUBCOMMANDS = ["run", "record", "vo", "vocab", "calibrate", "sweep", "figures", "check", "pgo"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="slamsim", description=__doc__)
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", required=True)
    for name in SUBCOMMANDS:
        importlib.import_module(f"simulator.cli.cmd_{name}").register(sub)  # a missing one is an error
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    command = "slamsim"
    try:  # from the first import on: Ctrl-C during start-up is one line too, and SIGTERM unwinds like it
        with terminate_like_interrupt():
            parser = build_parser()
            args = parser.parse_args(argv)
            command = f"slamsim {args.command}"
            logging.basicConfig(
                level=logging.DEBUG if args.verbose else logging.WARNING, format="%(levelname)s %(name)s: %(message)s"
            )
            return int(args.handler(args) or 0)
    except SlamsimError as exc:
        print(f"{command}: error: {' '.join(str(exc).splitlines())}", file=sys.stderr)  # one line, whatever it quotes
        return 2
    except OSError as exc:  # a read-only, full or missing place: the path and the reason, no traceback
        from simulator.input_files import os_error_message

        logging.getLogger(__name__).debug("OS error", exc_info=True)
        print(f"{command}: error: {os_error_message(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        report = exc.report if isinstance(exc, Interrupted) else ""
        print(f"{command}: interrupted" + (f": {report}" if report else ""), file=sys.stderr)
        return exc.exit_code if isinstance(exc, Interrupted) else 130
