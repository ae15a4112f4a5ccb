"""`slamsim calibrate [WORKLOAD ...] [--out PATH]`: fit the compute-time cost model on this machine.

A workload is a scenario file (rendered robots or TUM sequences) or a TUM-layout sequence folder;
the default is every file of scenarios/calibration/. The result goes to results/calibration/<host>.json
(the packaged default calibration is only ever read); a scenario uses it with `timing: {model: PATH}`.
"""

import argparse
import socket
from pathlib import Path
from typing import TYPE_CHECKING, Any

from simulator.code_digest import PACKAGE_DIR
from simulator.errors import ConfigError, SlamsimError
from simulator.output_paths import FileCheck, check_file_target
from simulator.paths import PROJECT_ROOT, results_dir, shared_data_dir

# Heavy modules (rich, OpenCV and GTSAM through the calibration) are imported where they are used:
# `slamsim --help` and the other commands start without them.
if TYPE_CHECKING:
    from rich.table import Table

    from simulator.system.cost_model import CostModel

WORKLOADS_DIR = PROJECT_ROOT / "scenarios" / "calibration"
CALIBRATION_FILE = FileCheck(frozenset({"format", "stages"}))


class SamplesFile(FileCheck):
    """A calibration's timed calls (parquet with slamsim's metadata)."""

    def __init__(self) -> None:
        super().__init__(frozenset())

    def __call__(self, path: Path) -> bool:
        from simulator.system.calibration import load_samples

        try:
            load_samples(path)
        except SlamsimError:
            return False
        return True


def register(sub: Any) -> None:
    parser = sub.add_parser("calibrate", help="time the real SLAM code and write the cost model's constants")
    parser.add_argument("workloads", nargs="*", type=Path,
                        help="scenario files or TUM-layout sequences (default: scenarios/calibration/*.yaml)")
    parser.add_argument("--out", type=Path, default=None,
                        help="calibration JSON to write (default: results/calibration/<host>.json)")
    parser.add_argument("--repeats", type=int, default=2, help="timed passes; each call's minimum is kept")
    parser.add_argument("--tracking-frames", type=int, default=600, help="frames tracked per sequence")
    parser.add_argument("--codec-every", type=int, default=10, help="every N-th keyframe through every codec")
    parser.add_argument("--refit", type=Path, nargs="+", default=None, metavar="SAMPLES",
                        help="fit again from the timed calls one or more calibrations saved (OUT.samples.parquet; "
                             "workloads timed in separate processes fit together), no timing")
    parser.add_argument("--parts", nargs="+", default=None, choices=["tracking", "codecs", "backend"],
                        help="time (or, with --refit, keep) only these parts: the frontend, the codecs, the backend's "
                             "stages (default: all); a part changed since is timed again and fitted with the others' "
                             "earlier calls by --refit OLD NEW")
    parser.set_defaults(handler=main)


def default_out() -> Path:
    return results_dir() / "calibration" / f"{socket.gethostname()}.json"


def _workload(path: Path) -> Any:
    from simulator.experiment.scenario import load_scenario, scenario_from_dict

    if path.is_dir():  # a TUM-layout sequence on its own
        raw = {
            "name": f"calibration_{path.name}", "source": "tum", "tum": {"sequences": [str(path.resolve())]},
            "duration_s": 1e9, "backend": {"vocabulary": {"dbow2_path": str(shared_data_dir() / "vocabulary" /
                                                                            "small_voc.yml.gz")}},
        }
        return scenario_from_dict(raw, path)
    return load_scenario(path)


def stage_table(model: "CostModel") -> "Table":
    from rich.table import Table

    table = Table(title="cost model: one fit per stage (relative errors on the calls it was fitted on)")
    for column in ("stage", "calls", "R²", "median err", "p95 err", "median call"):
        table.add_column(column, justify="right" if column != "stage" else "left")
    for name, cost in sorted(model.stages.items()):
        fit = cost.fit
        if fit is None:
            table.add_row(name, "-", "-", "-", "-", "-")
            continue
        table.add_row(name, str(fit.samples), f"{fit.r2:.3f}", f"{fit.median_rel_error:.1%}",
                      f"{fit.p95_rel_error:.1%}", f"{fit.measured_median_s * 1e3:.3f} ms")
    return table


def main(args: argparse.Namespace) -> int:
    from rich.console import Console

    from simulator.system.calibration import (
        Part,
        calibrate,
        fit_model,
        host_name,
        load_samples,
        merge_samples,
        only_parts,
        save_samples,
    )
    from simulator.system.cost_model import DEFAULT_CALIBRATION

    out = args.out if args.out is not None else default_out()
    if PACKAGE_DIR in out.resolve().parents:
        raise ConfigError(f"{out}: slamsim does not write into its own package (the packaged calibration "
                          f"{DEFAULT_CALIBRATION.name} is only read); write elsewhere")
    check_file_target(out, is_ours=CALIBRATION_FILE, what="a calibration file")
    for name, value in (("--repeats", args.repeats), ("--tracking-frames", args.tracking_frames),
                        ("--codec-every", args.codec_every)):
        if value < 1:
            raise ConfigError(f"{name} must be >= 1, got {value}")
    console = Console()
    samples_out = out.with_suffix(".samples.parquet")
    parts = frozenset(Part(p) for p in args.parts) if args.parts else frozenset(Part)
    if args.refit is not None:
        samples, info = merge_samples([load_samples(path) for path in args.refit])
        info = {**info, "refit_from": [str(p) for p in args.refit]}
        if args.parts:  # the kept calls are written beside OUT, to be fitted with other parts' later
            check_file_target(samples_out, is_ours=SamplesFile(), what="a calibration samples file")
            samples, info = only_parts(samples, info, parts)
            save_samples(samples, info, samples_out)
        model = fit_model(samples, host_name(), info)
    else:
        paths = args.workloads or sorted(WORKLOADS_DIR.glob("*.yaml"))
        workloads = [_workload(p) for p in paths]
        check_file_target(samples_out, is_ours=SamplesFile(), what="a calibration samples file")
        with console.status(f"timing the real code on {len(workloads)} workload(s), {args.repeats} passes each"):
            model = calibrate(workloads, args.repeats, args.tracking_frames, args.codec_every, samples_out, parts)
    model.save(out)
    console.print(stage_table(model))
    console.print(f"machine load while timing: {model.info.get('machine_load')}")
    console.print(f"wrote {out} (digest {model.digest()}); use it with `timing: {{model: {out}}}`")
    if args.refit is None or args.parts:
        console.print(f"the timed calls: {samples_out} (re-fit with `slamsim calibrate --refit {samples_out}`)")
    return 0
