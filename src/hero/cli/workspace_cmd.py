"""`hero workspace`: the paper's reachable-workspace table (appendix, Table 7) with plots and voxels."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path


def add_parser(sub) -> None:
    from hero.cli.main import finite_float

    p = sub.add_parser("workspace", help="reachable workspace volumes, arms-only vs arms + waist (paper Table 7)")
    p.add_argument("--resolution", type=finite_float, default=0.02, help="grid step (m), 0.005–0.5 (paper: 0.02)")
    p.add_argument(
        "--tolerance",
        type=finite_float,
        default=None,
        help="palm position tolerance (m) for a point to count as reachable (default 0.005)",
    )
    p.add_argument("--no-self-collision", action="store_true", help="do not reject self-colliding solutions")
    p.add_argument(
        "--waist-yaw-limit",
        type=finite_float,
        default=None,
        metavar="RAD",
        help="narrow the waist yaw to ±RAD (the model allows ±2.618) for the arms + waist setting",
    )
    p.add_argument("--workers", type=int, default=2, help="worker processes (default: 2, one per core)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="runs/workspace", help="output folder (default: runs/workspace)")
    p.set_defaults(func=run)


def config_from_args(args: argparse.Namespace):
    import dataclasses

    from hero.kinematics.batched_ik import BatchedIkConfig
    from hero.kinematics.workspace import WorkspaceConfig, WorkspaceGrid

    ik = BatchedIkConfig(self_collision=not args.no_self_collision)
    if args.tolerance is not None:
        ik = dataclasses.replace(ik, position_tolerance=args.tolerance)
    return WorkspaceConfig(
        grid=WorkspaceGrid(resolution=args.resolution),
        ik=ik,
        seed=args.seed,
        waist_yaw_limit=args.waist_yaw_limit,
        workers=args.workers,
    )


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from hero.bench.workspace import write_workspace_outputs
    from hero.kinematics.workspace import analyse_workspace

    cfg = config_from_args(args)  # validates before anything runs
    command = "hero " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    with tqdm(total=1, desc="workspace IK", unit="pt", file=sys.stderr, mininterval=0.5) as bar:

        def progress(done: int, total: int) -> None:
            bar.total = total
            bar.update(done - bar.n)

        ws = analyse_workspace(cfg, progress=progress)
    out = Path(args.out)
    write_workspace_outputs(ws, out, command)
    print((out / "report.md").read_text())
    print(f"wrote {out}/report.md, results.json, voxels.npz, slices.png, view3d.png")
    return 0
