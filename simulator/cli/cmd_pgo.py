"""`slamsim pgo FILE.g2o [--robust KERNEL] [--out FILE]`: batch-optimise a g2o pose graph.

Initial poses, one rule for every file: a node's VERTEX line, else chained from the edges in file order
(GTSAM's readG2o rule). A prior of variance 1e-8 on the lowest-numbered node fixes the gauge. Prints chi²
(2 x GTSAM's graph error, plain Gaussian, before and after), LM iterations and times.
"""

import argparse
import os
import tempfile
import time
from pathlib import Path
from typing import Any

KERNELS = ["none", "huber", "cauchy", "gnc"]


def register(sub: Any) -> None:
    p = sub.add_parser(
        "pgo",
        help="optimise a g2o pose graph (EDGE_SE2 / EDGE_SE3:QUAT) with the project's pose-graph code",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("file", type=Path, help="g2o file, 2D or 3D, with or without VERTEX lines")
    p.add_argument("--robust", choices=KERNELS, default="none", help="kernel on loop edges (|i - j| != 1)")
    p.add_argument(
        "--kernel-width", type=float, default=3.0, help="Huber / Cauchy width, whitened units (GNC: 0.99 chi² quantile)"
    )
    p.add_argument("--max-iterations", type=int, default=100, help="LM iteration cap")
    p.add_argument("--relative-tol", type=float, default=1e-5, help="LM relative error decrease to stop at")
    p.add_argument("--out", type=Path, default=None, help="write the optimised graph here (g2o)")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    # Heavy imports here, so that `slamsim --help` does not load GTSAM.
    from simulator.errors import ConfigError
    from simulator.output_paths import check_file_target
    from simulator.slam.backend_config import RobustKernel
    from simulator.slam.g2o_io import is_written_by_pgo, read_g2o, write_g2o
    from simulator.slam.pgo import PgoSettings, optimize_g2o

    if args.kernel_width <= 0 or args.max_iterations < 1 or args.relative_tol <= 0:
        raise ConfigError(
            f"pgo: --kernel-width {args.kernel_width}, --max-iterations {args.max_iterations} and "
            f"--relative-tol {args.relative_tol} must be positive"
        )
    if args.out is not None:
        check_file_target(args.out, is_ours=is_written_by_pgo, what="a g2o file")
    t0 = time.perf_counter()
    graph = read_g2o(args.file)
    load_s = time.perf_counter() - t0
    kernel = RobustKernel(args.robust)
    result = optimize_g2o(graph, PgoSettings(kernel, args.kernel_width, args.max_iterations, args.relative_tol))
    s = result.stats
    n_vertex = len(graph.vertices)
    n_nodes = len(graph.nodes)
    if n_vertex == n_nodes:
        init = "from VERTEX lines"
    elif n_vertex == 0:
        init = "chained from the edges (no VERTEX lines)"
    else:
        init = f"{n_vertex} from VERTEX lines, {n_nodes - n_vertex} chained from the edges"
    print(f"{args.file.name}: {graph.dim}D, {n_nodes} poses, {len(graph.edges)} edges; initial poses {init}")
    print(
        f"chi2 {result.chi2_initial:.6g} -> {result.chi2:.6f}, {s.iterations} LM iterations "
        f"({'converged' if s.converged else 'not converged'})"
    )
    if kernel != RobustKernel.NONE:
        print(f"{kernel.value} objective (2 x error) {2 * s.error_before:.6g} -> {2 * s.error_after:.6f}")
        if s.loop_weights:
            outliers = sum(w < 0.5 for w in s.loop_weights.values())
            print(f"GNC: {outliers} of {len(s.loop_weights)} loop edges rejected (weight < 0.5)")
    print(f"time: load {load_s:.3f} s, build {result.build_s:.3f} s, optimise {result.optimize_s:.3f} s")
    if args.out is not None:
        note = f"{args.file.name} optimised, chi2 {result.chi2:.6f}, {s.iterations} iterations"
        args.out.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=args.out.parent, prefix=f".{args.out.name}.", suffix=".partial")
        os.close(fd)
        try:
            write_g2o(Path(tmp), graph, result.poses, note)
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)  # mkstemp's 0600 is not what a plain write would give
            check_file_target(args.out, is_ours=is_written_by_pgo, what="a g2o file")
            os.replace(tmp, args.out)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
        print(f"optimised poses: {args.out}")
    return 0
