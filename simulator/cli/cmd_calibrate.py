"""`slamsim calibrate [SEQUENCE_DIR ...] [--out PATH]`: fit the compute-time cost model on this machine."""

import argparse
from pathlib import Path
from typing import Any

# Heavy modules (OpenCV, GTSAM through the calibration) are imported in main(): `slamsim --help` and
# the other commands start without them.


def register(sub: Any) -> None:
    parser = sub.add_parser("calibrate", help="time the real SLAM code and write the cost model's constants")
    parser.add_argument("sequences", nargs="*", type=Path, help="TUM-layout sequences (default: shared TUM data)")
    parser.add_argument(
        "--out", type=Path, default=None, help="calibration JSON to write (default: the packaged calibration)"
    )
    parser.add_argument("--max-frames", type=int, default=None)
    parser.set_defaults(handler=main)


def main(args: argparse.Namespace) -> int:
    from rich.console import Console

    from simulator.output_paths import FileCheck, check_file_target
    from simulator.paths import shared_data_dir
    from simulator.slam.vocabulary import load_dbow2
    from simulator.system.calibration import calibrate
    from simulator.system.cost_model import DEFAULT_CALIBRATION, CostModel

    out = args.out if args.out is not None else DEFAULT_CALIBRATION
    check_file_target(out, is_ours=FileCheck(frozenset(CostModel.OPERATIONS)), what="a calibration file")
    sequences = args.sequences or [shared_data_dir() / "tum" / "fr1_rpy_100"]
    vocabulary = load_dbow2(shared_data_dir() / "vocabulary" / "small_voc.yml.gz")
    console = Console()
    with console.status("timing the frontend and the backend"):
        model = calibrate(sequences, vocabulary, max_frames=args.max_frames)
    model.save(out)
    console.print(model.notes)
    console.print(f"wrote {out}")
    return 0
