"""`slamsim record SCENARIO.yaml [--out DIR] [--seed N]`: render every agent's RGB-D sequence into the
frame cache (reused when already there and intact) and print where each one is."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("record", help="render the scenario's RGB-D sequences (TUM layout, cached)")
    parser.add_argument("scenario", type=Path, help="scenario YAML with a world: section")
    parser.add_argument("--out", type=Path, default=None, help="also link each agent's sequence into DIR")
    parser.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    parser.add_argument("--processes", type=int, default=None, help="renderer processes (default: one per CPU)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "--verify", action="store_true", help="check every cached file's SHA-256 (default: sizes and times)"
    )
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from simulator.world.recording import record_world
    from simulator.world.scenario_world import load_world_request

    request = load_world_request(args.scenario)
    seed = request.seed if args.seed is None else args.seed
    results = record_world(
        request.world,
        request.duration_s,
        seed,
        out_dir=args.out,
        progress=not args.no_progress,
        processes=args.processes,
        scene_dir=args.scenario.resolve().parent,
        verify_checksums=args.verify,
    )
    for r in results:
        state = "cached" if r.reused else "rendered"
        print(f"agent {r.agent_id}: {r.n_frames} frames, {state}, {r.path}")
    return 0
