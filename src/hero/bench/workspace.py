"""`hero bench workspace`: the batched reachability solver against a careful per-point reference.

Reference: mink (differential IK, daqp QP) on a reduced MuJoCo model whose only joints are the solved
ones (pelvis fixed at the identity, other joints welded), position-only FrameTask on the palm site,
joint limits as QP constraints (ConfigurationLimit), several seeds (the default pose, then uniform random
collision-free configurations, the first few of them those of its own random library whose palms (by
MuJoCo's FK) lie nearest the target; every other seed also keeps the forearm and hand 2 cm from the body
with mink's CollisionAvoidanceLimit on MuJoCo's own geoms, then restarts around solutions that reached the
target only in self-collision) and a generous iteration budget per seed; a seed succeeds when the palm residual is
within the same tolerance and the same self-collision check (sphere model) passes on its solution. The
two solvers share nothing else: the reference uses MuJoCo's FK, its own seeds and no geometric bound.

Protocol: random grid points (uniform over the grid points the conservative bound keeps, since the
points it rejects are unreachable by construction), one random (hand, waist) setting each; agreement of
the verdicts, reference-reachable points missed, and time per point of both solvers on the same points in
the same run. The full four-setting table at the requested resolution is timed in the same run.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from hero.errors import InvalidInputError
from hero.kinematics.batched_ik import BatchedIK, BatchedIkConfig, SeedLibrary, _robot, _spheres
from hero.kinematics.workspace import WorkspaceConfig, WorkspaceGrid, analyse_workspace, outer_bound, solve_points
from hero.robot import g1
from hero.robot.g1 import Hand
from hero.robot.model import build_robot_spec


@dataclass(frozen=True)
class ReferenceConfig:
    """The per-point reference solver's budget."""

    seeds: int = 16  # the default pose, then library and random configurations (tried until one succeeds)
    max_iterations: int = 300  # per seed
    stall_iterations: int = 30  # stop a seed after this many iterations without 0.1 mm of progress
    damping: float = 1e-3  # FrameTask Levenberg–Marquardt damping
    dt: float = 1.0  # integration step of the differential IK
    avoidance_distance: float = 0.02  # m kept between forearm/hand and body on the collision-avoiding seeds
    near_seeds: int = 8  # seeds from the reference's own library, nearest palms first
    collision_retries: int = 16  # restarts near solutions that reached the target only in self-collision
    collision_perturbation: float = 0.6  # rad per joint, the size of those restarts' offsets
    library_samples: int = 20_000
    library_seed: int = 12345

    def __post_init__(self) -> None:
        for name, lo, hi in (("seeds", 1, 64), ("max_iterations", 1, 100_000), ("stall_iterations", 1, 100_000)):
            v = getattr(self, name)
            if int(v) != v or not lo <= v <= hi:
                raise InvalidInputError(f"ReferenceConfig.{name} must be an integer in [{lo}, {hi}], got {v}")
        if not (self.damping >= 0 and self.dt > 0):
            raise InvalidInputError("ReferenceConfig.damping must be ≥ 0 and dt > 0")


class MinkReference:
    """Per-point position-only IK with mink for one palm, waist enabled or locked."""

    def __init__(self, solver: BatchedIK, config: ReferenceConfig | None = None, model_file: str | None = None):
        import mink

        self._mink = mink
        self.config = config or ReferenceConfig()
        self.solver = solver
        keep = set(solver.chain.names[solver.num_virtual :])
        spec = build_robot_spec(model_file)
        for j in list(spec.joints):
            if j.type == mujoco.mjtJoint.mjJNT_FREE or j.name not in keep:
                spec.delete(j)
        # name the colliding geoms: the forearm and hand of the solved arm against the rest of the body
        hand = solver.hand.value
        moving, others = [], []
        count: dict[str, int] = {}
        for geom in spec.geoms:
            if geom.contype == 0 and geom.conaffinity == 0:
                continue
            body = geom.parent.name
            if not body:
                continue
            count[body] = count.get(body, 0) + 1
            geom.name = f"{body}:{count[body]}"
            is_arm = body.startswith(f"{hand}_") and not any(k in body for k in ("hip", "knee", "ankle"))
            if is_arm and not body.startswith(f"{hand}_shoulder"):
                moving.append(geom.name)
            elif not is_arm:
                others.append(geom.name)
        pelvis = spec.body(g1.PELVIS_BODY)
        pelvis.pos, pelvis.quat = [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]
        self.model = spec.compile()
        self.names = tuple(self.model.joint(i).name for i in range(self.model.njnt))
        self._to_chain = np.array([self.names.index(n) for n in solver.chain.names])  # chain var -> qpos
        self.configuration = mink.Configuration(self.model)
        self.task = mink.FrameTask(
            g1.PALM_SITE[solver.hand], "site", position_cost=1.0, orientation_cost=0.0, lm_damping=self.config.damping
        )
        self.limits = [mink.ConfigurationLimit(self.model)]
        self.avoiding = self.limits + [
            mink.CollisionAvoidanceLimit(
                self.model,
                [(moving, others)],
                minimum_distance_from_collisions=self.config.avoidance_distance,
                collision_detection_distance=self.config.avoidance_distance + 0.05,
            )
        ]
        self._site = self.model.site(g1.PALM_SITE[solver.hand]).id
        # the reference's own seed library (random collision-free configurations; palms by MuJoCo's FK)
        lib_rng = np.random.default_rng(self.config.library_seed)
        q_lib = solver.chain.random_q(self.config.library_samples, lib_rng)
        q_lib = q_lib[~solver.in_collision(q_lib)]
        d = mujoco.MjData(self.model)
        p_lib = np.empty((len(q_lib), 3))
        for i, qc in enumerate(q_lib):
            d.qpos[self._to_chain] = qc
            mujoco.mj_kinematics(self.model, d)
            p_lib[i] = d.site_xpos[self._site]
        from scipy.spatial import cKDTree

        self._library = SeedLibrary(q_lib, p_lib, solver.q_default.copy())
        self._tree = cKDTree(p_lib)

    def _q_chain(self, qpos: NDArray[np.float64]) -> NDArray[np.float64]:
        return qpos[self._to_chain]

    def solve(self, p: NDArray[np.float64], rng: np.random.Generator) -> tuple[bool, float, int]:
        """(reachable, best residual (m), iterations) for one target in the pelvis frame."""
        mink, cfg, tol = self._mink, self.config, self.solver.config.position_tolerance
        self.task.set_target(mink.SE3.from_translation(np.asarray(p, dtype=float)))
        lo, hi = self.solver.chain.lower, self.solver.chain.upper
        best_all, iters = np.inf, 0
        near = self._library.q[self._tree.query(p, k=cfg.near_seeds)[1]] if cfg.near_seeds else []
        collided: list[NDArray[np.float64]] = []
        for s in range(cfg.seeds + cfg.collision_retries):
            # seeds 0, 1: the default pose; then the configurations of the reference's own random library
            # whose palms lie nearest the target; then random collision-free configurations. Odd seeds keep
            # the forearm and hand clear of the body in the QP (mink's collision avoidance on MuJoCo's geoms).
            # If all of them reached the target only in self-collision: restarts from those solutions moved
            # by up to ±collision_perturbation rad per joint.
            q_chain = self.solver.q_default.copy()
            if s >= cfg.seeds:
                if not collided:
                    break
                base = collided[(s - cfg.seeds) % len(collided)]
                q_chain = np.clip(base + rng.uniform(-1, 1, size=base.shape) * cfg.collision_perturbation, lo, hi)
            elif 2 <= s < 2 + cfg.near_seeds:
                q_chain = near[s - 2].copy()
            elif s >= 2:
                for _ in range(20):
                    q_chain = rng.uniform(lo, hi)
                    if not self.solver.in_collision(q_chain[None])[0]:
                        break
            limits = self.avoiding if s % 2 else self.limits
            qpos = np.zeros(self.model.nq)
            qpos[self._to_chain] = q_chain
            self.configuration.update(qpos)
            best, since = np.inf, 0
            for _ in range(cfg.max_iterations):
                err = float(np.linalg.norm(self.configuration.data.site_xpos[self._site] - p))
                if err <= tol:
                    break
                if err < best - 1e-4:
                    best, since = err, 0
                else:
                    since += 1
                    if since >= cfg.stall_iterations:
                        break
                try:
                    v = mink.solve_ik(self.configuration, [self.task], cfg.dt, "daqp", damping=1e-12, limits=limits)
                except mink.exceptions.NoSolutionFound:
                    break  # an infeasible QP (e.g. a seed already too close): the next seed
                self.configuration.integrate_inplace(v, cfg.dt)
                iters += 1
            err = float(np.linalg.norm(self.configuration.data.site_xpos[self._site] - p))
            best_all = min(best_all, err)
            if err <= tol:
                q = self._q_chain(self.configuration.q)
                if not self.solver.in_collision(q[None])[0]:
                    return True, err, iters
                collided.append(q.copy())
        return False, best_all, iters


@dataclass(frozen=True)
class WorkspaceBenchConfig:
    """``points`` random grid points; the table is timed at ``resolution``."""

    points: int = 2000
    resolution: float = 0.02
    seed: int = 0
    ik: BatchedIkConfig = field(default_factory=BatchedIkConfig)
    reference: ReferenceConfig = field(default_factory=ReferenceConfig)
    table: bool = True  # also time the full four-setting table

    def __post_init__(self) -> None:
        if int(self.points) != self.points or not 10 <= self.points <= 1_000_000:
            raise InvalidInputError(f"points must be an integer in [10, 1000000], got {self.points}")
        WorkspaceGrid(resolution=self.resolution)  # validates


def _sample_problems(cfg: WorkspaceBenchConfig, solvers: dict, rng: np.random.Generator):
    """Random (point, hand, waist) problems, points uniform over each setting's bound-kept grid points."""
    pts = WorkspaceGrid(resolution=cfg.resolution).points()
    keys = list(solvers)
    which = rng.integers(len(keys), size=cfg.points)
    out_p, out_k = np.empty((cfg.points, 3)), np.empty(cfg.points, dtype=int)
    for i, key in enumerate(keys):
        sel = np.flatnonzero(which == i)
        kept = np.flatnonzero(outer_bound(solvers[key]).may_reach(pts, cfg.ik.position_tolerance))
        out_p[sel] = pts[rng.choice(kept, size=sel.size, replace=True)]
        out_k[sel] = i
    return out_p, out_k, keys


def run_workspace_bench(
    cfg: WorkspaceBenchConfig, out: Path, command: str, progress: Callable[[str, int, int], None] | None = None
) -> dict:
    """Agreement and throughput against the reference, and the table's wall time; writes results.json and
    report.md into ``out``. Returns the results dictionary."""
    from hero.bench.paper_numbers import PAPER_TABLE7_WORKSPACE_M3
    from hero.bench.report import write_json

    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(cfg.seed)
    robot = _robot(None)
    spheres = _spheres(None) if cfg.ik.self_collision else None
    solvers = {
        (h, w): BatchedIK(h, waist=w, config=cfg.ik, robot=robot, spheres=spheres) for w in (False, True) for h in Hand
    }
    P, K, keys = _sample_problems(cfg, solvers, rng)

    # batched solver on the sampled problems (each setting's points in one call, with its bound)
    batched = np.zeros(cfg.points, dtype=bool)
    batched_residual = np.zeros(cfg.points)
    t0 = time.perf_counter()
    for i, key in enumerate(keys):
        sel = np.flatnonzero(K == i)
        if sel.size:
            samples = int(np.clip(10 * sel.size, 4000, WorkspaceConfig().seed_samples))  # seed library ∝ batch
            r, _, _, _, res = solve_points(solvers[key], P[sel], samples, np.random.default_rng([cfg.seed, 7, i]))
            batched[sel], batched_residual[sel] = r, res
    t_batched = time.perf_counter() - t0

    # the per-point reference on the same problems
    refs = {key: MinkReference(solvers[key], cfg.reference) for key in keys}
    reference = np.zeros(cfg.points, dtype=bool)
    residual = np.zeros(cfg.points)
    ref_rng = np.random.default_rng([cfg.seed, 11])
    t0 = time.perf_counter()
    for j in range(cfg.points):
        ok, res, _ = refs[keys[K[j]]].solve(P[j], ref_rng)
        reference[j], residual[j] = ok, res
        if progress is not None:
            progress("reference", j + 1, cfg.points)
    t_reference = time.perf_counter() - t0

    agree = batched == reference
    missed = reference & ~batched
    extra = batched & ~reference
    per = {}
    for i, (h, w) in enumerate(keys):
        sel = K == i
        per[f"{h.value}/{'arms_waist' if w else 'arms_only'}"] = {
            "points": int(sel.sum()),
            "reference_reachable": int(reference[sel].sum()),
            "agreement": float(agree[sel].mean()) if sel.any() else None,
            "missed": int(missed[sel].sum()),
            "extra": int(extra[sel].sum()),
        }
    results: dict = {
        "command": command,
        "points": cfg.points,
        "resolution_m": cfg.resolution,
        "position_tolerance_m": cfg.ik.position_tolerance,
        "self_collision": cfg.ik.self_collision,
        "agreement": float(agree.mean()),
        "reference_reachable": int(reference.sum()),
        "missed": int(missed.sum()),
        "missed_fraction_of_reference_reachable": float(missed.sum() / max(1, reference.sum())),
        "extra": int(extra.sum()),
        "disagreements": [
            {
                "point_m": [round(float(v), 4) for v in P[j]],
                "hand": keys[K[j]][0].value,
                "waist": bool(keys[K[j]][1]),
                "reference_reachable": bool(reference[j]),
                "batched_residual_m": float(batched_residual[j]),
                "reference_residual_m": float(residual[j]),
            }
            for j in np.flatnonzero(~agree)
        ],
        "per_setting": per,
        "batched_seconds": t_batched,
        "reference_seconds": t_reference,
        "batched_ms_per_point": 1e3 * t_batched / cfg.points,
        "reference_ms_per_point": 1e3 * t_reference / cfg.points,
        "throughput_ratio": t_reference / max(t_batched, 1e-9),
        "load_average": list(_loadavg()),
    }
    if cfg.table:
        wcfg = WorkspaceConfig(grid=WorkspaceGrid(resolution=cfg.resolution), ik=cfg.ik, seed=cfg.seed)
        t0 = time.perf_counter()
        ws = analyse_workspace(wcfg, progress=None if progress is None else (lambda d, n: progress("table", d, n)))
        results["table_wall_seconds"] = time.perf_counter() - t0
        results["table_cpu_seconds"] = ws.cpu_seconds
        results["table_workers"] = wcfg.workers
        results["table_m3"] = ws.table()
        results["paper_table_m3"] = {k: dict(v) for k, v in PAPER_TABLE7_WORKSPACE_M3.items()}
        results["load_average_after"] = list(_loadavg())
    write_json(out / "results.json", results)
    (out / "report.md").write_text(format_bench_report(results))
    return results


def _loadavg() -> tuple[float, float, float]:
    try:
        import os

        return os.getloadavg()
    except OSError:  # pragma: no cover
        return (float("nan"),) * 3


def format_bench_report(r: dict) -> str:
    """Markdown: agreement, misses, timing and (if run) the table's wall time against the targets."""

    def mark(ok: bool) -> str:
        return "yes" if ok else "**no**"

    lines = [
        "# Workspace solver benchmark",
        "",
        f"Command: `{r['command']}`",
        "",
        f"{r['points']} random grid points (resolution {r['resolution_m']} m, uniform over the points the "
        f"conservative bound keeps), one random (hand, waist) setting each; tolerance "
        f"{1e3 * r['position_tolerance_m']:.1f} mm, self-collision {'on' if r['self_collision'] else 'off'}. "
        "Reference: mink + daqp per point, several seeds.",
        "",
        "| measurement | value | target | met |",
        "|---|---|---|---|",
        f"| agreement with the reference | {100 * r['agreement']:.2f} % | ≥ 99 % | {mark(r['agreement'] >= 0.99)} |",
        f"| reference-reachable points missed | {r['missed']} / {r['reference_reachable']} "
        f"({100 * r['missed_fraction_of_reference_reachable']:.2f} %) | ≤ 1 % | "
        f"{mark(r['missed_fraction_of_reference_reachable'] <= 0.01)} |",
        f"| points reachable for the batched solver only | {r['extra']} | – | – |",
        f"| batched solver, ms per point | {r['batched_ms_per_point']:.3f} | – | – |",
        f"| reference, ms per point | {r['reference_ms_per_point']:.2f} | – | – |",
        f"| throughput ratio (same points, same run) | {r['throughput_ratio']:.0f}× | ≥ 50× | "
        f"{mark(r['throughput_ratio'] >= 50)} |",
    ]
    if "table_wall_seconds" in r:
        lines.append(
            f"| full four-setting table at {r['resolution_m']} m, wall | {r['table_wall_seconds']:.1f} s | "
            f"≤ 60 s | {mark(r['table_wall_seconds'] <= 60)} |"
        )
        if "table_cpu_seconds" in r:
            lines.append(
                f"| the same, CPU time ({r['table_workers']} worker processes) | "
                f"{r['table_cpu_seconds']:.1f} s | – | – |"
            )
    lines += [
        "",
        f"Load average (1, 5, 15 min) at the start: {', '.join(f'{x:.2f}' for x in r['load_average'])}"
        + (
            f"; after the table: {', '.join(f'{x:.2f}' for x in r['load_average_after'])}"
            if "load_average_after" in r
            else ""
        )
        + " (2 cores, shared).",
        "",
        "| setting | points | reference reachable | agreement | missed | extra |",
        "|---|---|---|---|---|---|",
    ]
    for k, v in r["per_setting"].items():
        ag = "–" if v["agreement"] is None else f"{100 * v['agreement']:.2f} %"
        lines.append(f"| {k} | {v['points']} | {v['reference_reachable']} | {ag} | {v['missed']} | {v['extra']} |")
    if "table_m3" in r:
        lines += [
            "",
            "| configuration | single arm (m³) | both arms (m³) | paper single | paper both |",
            "|---|---|---|---|---|",
        ]
        for key, label in (("arms_only", "Arms-only (14 DoFs)"), ("arms_waist", "Arms+Waist (17 DoFs)")):
            t, p = r["table_m3"][key], r["paper_table_m3"][key]
            lines.append(f"| {label} | {t['single']:.3f} | {t['both']:.3f} | {p['single']:.3f} | {p['both']:.3f} |")
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------------------------- outputs
def workspace_results(ws, command: str) -> dict:
    """The JSON-ready summary of a :class:`~hero.kinematics.workspace.WorkspaceResult`."""
    from hero.bench.paper_numbers import PAPER_TABLE7_WORKSPACE_M3

    g = ws.config.grid
    return {
        "command": command,
        "frame": "pelvis (robot base link) frame, pelvis fixed upright; x forward, y left, z up",
        "grid": {
            "x_range_m": list(g.x_range),
            "y_range_m": list(g.y_range),
            "z_range_m": list(g.z_range),
            "resolution_m": g.resolution,
            "shape": list(g.shape),
            "points": int(np.prod(g.shape)),
        },
        "reachable_if": {
            "position_tolerance_m": ws.config.ik.position_tolerance,
            "iteration_budget_per_start": ws.config.ik.max_iterations,
            "starts": ws.config.ik.starts,
            "self_collision": ws.config.ik.self_collision,
            "collision_clearance_m": ws.config.ik.collision_clearance,
            "waist_yaw_limit_rad": ws.config.waist_yaw_limit,
        },
        "volumes_m3": ws.table(),
        "paper_table7_m3": {k: dict(v) for k, v in PAPER_TABLE7_WORKSPACE_M3.items()},
        "settings": [
            {
                "hand": s.hand.value,
                "waist": s.waist,
                "reachable_points": int(s.reachable.sum()),
                "bound_kept_points": s.candidates,
                "seconds": s.seconds,
                "iterations": s.iterations,
                "reachable_by_start": list(s.by_start),
            }
            for s in ws.settings.values()
        ],
        "wall_seconds": ws.seconds,
        "cpu_seconds": ws.cpu_seconds,
        "workers": ws.config.workers,
        "load_average": list(_loadavg()),
    }


def workspace_markdown(res: dict) -> str:
    """Table 7 beside ours, with what reachable means here."""
    t, p = res["volumes_m3"], res["paper_table7_m3"]
    r = res["reachable_if"]
    g = res["grid"]
    lines = [
        "# Reachable workspace volume (paper appendix, Table 7)",
        "",
        f"Command: `{res['command']}`",
        "",
        f"Grid x ∈ {g['x_range_m']}, y ∈ {g['y_range_m']}, z ∈ {g['z_range_m']} m in the {res['frame']}, "
        f"{g['resolution_m']} m ({g['points']} points). Reachable: the batched IK brings the palm site within "
        f"{1e3 * r['position_tolerance_m']:.1f} mm in ≤ {r['iteration_budget_per_start']} iterations from one of "
        f"{r['starts']} starts, joint limits as constraints, self-collision "
        f"{'checked (sphere model)' if r['self_collision'] else 'not checked'}"
        + ("" if r.get("waist_yaw_limit_rad") is None else f", waist yaw narrowed to ±{r['waist_yaw_limit_rad']} rad")
        + ". Volume = count × resolution³.",
        "",
        "| configuration | single arm (m³) | both arms (m³) | paper single arm | paper both arms |",
        "|---|---|---|---|---|",
    ]
    for key, label in (("arms_only", "Arms-only (14 DoFs)"), ("arms_waist", "Arms+Waist (17 DoFs)")):
        lines.append(
            f"| {label} | {t[key]['single']:.3f} (L {t[key]['single_left']:.3f} / R "
            f"{t[key]['single_right']:.3f}) | {t[key]['both']:.3f} | {p[key]['single']:.3f} | {p[key]['both']:.3f} |"
        )
    a, w = t["arms_only"], t["arms_waist"]
    lines += [
        "",
        f"Waist gain: single arm ×{w['single'] / max(a['single'], 1e-12):.2f} (paper ×"
        f"{p['arms_waist']['single'] / p['arms_only']['single']:.2f}), both arms ×"
        f"{w['both'] / max(a['both'], 1e-12):.2f} (paper ×{p['arms_waist']['both'] / p['arms_only']['both']:.2f}).",
        "",
        "| hand | waist | bound kept | reachable | seconds | IK iterations |",
        "|---|---|---|---|---|---|",
    ]
    for s in res["settings"]:
        lines.append(
            f"| {s['hand']} | {'on' if s['waist'] else 'off'} | {s['bound_kept_points']} | "
            f"{s['reachable_points']} | {s['seconds']:.1f} | {s['iterations']} |"
        )
    load = res.get("load_average")
    lines += [
        "",
        f"Wall time of the analysis: {res['wall_seconds']:.1f} s"
        + (
            f"; CPU time {res['cpu_seconds']:.1f} s over {res['workers']} worker processes"
            if "cpu_seconds" in res
            else ""
        )
        + ("" if not load else f"; load average {load[0]:.2f} on 2 cores")
        + ".",
        "",
    ]
    return "\n".join(lines)


def plot_workspace(ws, out: Path, heights: tuple[float, ...] = (-0.1, 0.1, 0.3, 0.5, 0.7)) -> list[Path]:
    """PNG slices at several heights (arms-only against arms + waist, both arms) and a 3-D view."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g = ws.config.grid
    xs, ys, zs = g.axis(0), g.axis(1), g.axis(2)
    both = (Hand.LEFT, Hand.RIGHT)
    arms, waist = ws.mask(False, both), ws.mask(True, both)
    paths = []
    fig, axes = plt.subplots(1, len(heights), figsize=(2.6 * len(heights), 4.6), squeeze=False)
    for ax, h in zip(axes[0], heights):
        k = int(np.argmin(np.abs(zs - h)))
        img = np.zeros((len(xs), len(ys)))
        img[waist[:, :, k]] = 1
        img[arms[:, :, k]] = 2
        ax.imshow(
            img.T,
            origin="lower",
            extent=(xs[0], xs[-1], ys[0], ys[-1]),
            cmap=matplotlib.colors.ListedColormap(["white", "tab:orange", "tab:blue"]),
            vmin=0,
            vmax=2,
            interpolation="nearest",
            aspect="equal",
        )
        ax.set_title(f"z = {zs[k]:+.2f} m")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
    handles = [
        matplotlib.patches.Patch(color="tab:blue", label="arms-only (14 DoF)"),
        matplotlib.patches.Patch(color="tab:orange", label="added by the waist (17 DoF)"),
    ]
    fig.legend(handles=handles, loc="lower center", ncol=2)
    fig.suptitle("Reachable palm positions, both arms (pelvis frame; slices at heights z)")
    fig.tight_layout(rect=(0, 0.07, 1, 0.95))
    paths.append(out / "slices.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    fig = plt.figure(figsize=(11, 5))
    for i, (mask, title, color) in enumerate(
        ((arms, "arms-only (14 DoF)", "tab:blue"), (waist, "arms + waist (17 DoF)", "tab:orange"))
    ):
        ax = fig.add_subplot(1, 2, i + 1, projection="3d")
        # the outer shell only: reachable voxels with an unreachable 6-neighbour
        inner = mask.copy()
        for axis in range(3):
            for shift in (1, -1):
                inner &= np.roll(mask, shift, axis=axis)
        shell = mask & ~inner
        ix, iy, iz = np.nonzero(shell)
        step = max(1, len(ix) // 15000)
        ax.scatter(xs[ix[::step]], ys[iy[::step]], zs[iz[::step]], s=3, c=color, alpha=0.6)
        ax.set_title(f"{title}: {mask.sum() * g.voxel_volume:.3f} m³")
        ax.set_xlim(xs[0], xs[-1])
        ax.set_ylim(ys[0], ys[-1])
        ax.set_zlim(zs[0], zs[-1])
        ax.set_xlabel("x")
        ax.set_ylabel("y")
        ax.set_zlabel("z")
        ax.view_init(elev=20, azim=-135)
    fig.suptitle("Reachable workspace, both arms (pelvis frame, m)")
    fig.tight_layout()
    paths.append(out / "view3d.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    return paths


def write_workspace_outputs(ws, out: Path, command: str) -> dict:
    """results.json, report.md, voxels.npz (reachable masks and axes) and the plots, into ``out``."""
    from hero.bench.report import write_json

    out.mkdir(parents=True, exist_ok=True)
    res = workspace_results(ws, command)
    write_json(out / "results.json", res)
    (out / "report.md").write_text(workspace_markdown(res))
    g = ws.config.grid
    masks = {f"{s.hand.value}_{'arms_waist' if s.waist else 'arms_only'}": s.reachable for s in ws.settings.values()}
    np.savez_compressed(
        out / "voxels.npz", x=g.axis(0), y=g.axis(1), z=g.axis(2), resolution=g.resolution, command=command, **masks
    )
    if all(k in ws.settings for k in ((h, w) for h in Hand for w in (False, True))):
        plot_workspace(ws, out)
    return res
