"""A sphere model of the G1's collision geometry and a batched self-collision check on it.

The paper's IK (cuRobo) checks self-collision on spheres fitted to the robot's links; this module does the
same on CPU for N configurations at once. Each colliding geom of the MuJoCo model (meshes are collided as
their convex hulls) is covered by 1–4 spheres: points on its hull are split into slabs along the principal
axis and each slab gets the smallest axis-box-centred sphere holding its points, so the spheres contain the
geom up to the sampling of its surface. The check is arm-centred: the moving arm (its links, hand and open
fingers) against the torso, the pelvis, the legs and the other arm, and the torso against the legs;
adjacent links and pairs that already overlap in the reference pose are left out, as in
:mod:`hero.planning.collision`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import mujoco
import numpy as np
from numpy.typing import NDArray
from scipy.spatial import ConvexHull

from hero.errors import InvalidInputError
from hero.kinematics.serial_chain import ChainFK, SerialChain
from hero.robot import g1
from hero.robot.g1 import Hand
from hero.robot.model import RobotModel

_SURFACE_SAMPLES = 400  # random points per hull, besides its vertices


@dataclass(frozen=True)
class SphereSet:
    """Spheres in their bodies' frames: ``body[i]``, ``geom[i]``, ``center[i]`` (3,), ``radius[i]``."""

    body: NDArray[np.int_]
    geom: NDArray[np.int_]
    center: NDArray[np.float64]
    radius: NDArray[np.float64]

    def __len__(self) -> int:
        return len(self.radius)


def _geom_surface_points(model: mujoco.MjModel, g: int, rng: np.random.Generator) -> NDArray[np.float64]:
    """Points on the surface of geom ``g`` (its convex hull for meshes) in the geom frame."""
    t = mujoco.mjtGeom(int(model.geom_type[g]))
    size = model.geom_size[g]
    if t == mujoco.mjtGeom.mjGEOM_MESH:
        mid = int(model.geom_dataid[g])
        a, n = int(model.mesh_vertadr[mid]), int(model.mesh_vertnum[mid])
        v = model.mesh_vert[a : a + n].astype(float)
        hull = ConvexHull(v)
        tri = v[hull.simplices]  # (F, 3, 3)
        area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
        f = rng.choice(len(tri), size=_SURFACE_SAMPLES, p=area / area.sum())
        u, w = rng.random((2, _SURFACE_SAMPLES))
        flip = u + w > 1
        u[flip], w[flip] = 1 - u[flip], 1 - w[flip]
        pts = tri[f, 0] + u[:, None] * (tri[f, 1] - tri[f, 0]) + w[:, None] * (tri[f, 2] - tri[f, 0])
        return np.vstack([v[hull.vertices], pts])
    if t == mujoco.mjtGeom.mjGEOM_BOX:
        u = np.linspace(-1.0, 1.0, 7)
        grid = np.array([[a, b, c] for a in u for b in u for c in u])
        on_face = np.any(np.abs(grid) == 1.0, axis=1)
        return grid[on_face] * size
    if t in (mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_CAPSULE):
        r, h = size[0], size[1]
        ang = np.linspace(0, 2 * np.pi, 24, endpoint=False)
        ring = np.stack([r * np.cos(ang), r * np.sin(ang), np.zeros_like(ang)], 1)
        pts = [ring + [0, 0, z] for z in np.linspace(-h, h, 9)]
        if t == mujoco.mjtGeom.mjGEOM_CAPSULE:
            pts += [np.array([[0, 0, h + r], [0, 0, -h - r]])]
        return np.vstack(pts)
    if t == mujoco.mjtGeom.mjGEOM_SPHERE:
        return np.array([[0.0, 0.0, 0.0]])
    raise InvalidInputError(f"geom {g}: type {t} has no sphere fit")


def _cover(points: NDArray[np.float64], max_spheres: int) -> list[tuple[NDArray[np.float64], float]]:
    """1..max_spheres spheres along the principal axis that together contain ``points``."""
    c0 = points.mean(axis=0)
    _, s, Vt = np.linalg.svd(points - c0, full_matrices=False)
    local = (points - c0) @ Vt.T
    ext = local.max(axis=0) - local.min(axis=0)
    k = int(np.clip(np.ceil(ext[0] / max(ext[1], 1e-3) - 0.25), 1, max_spheres))
    edges = np.linspace(local[:, 0].min(), local[:, 0].max(), k + 1)
    out = []
    for i in range(k):
        sel = (local[:, 0] >= edges[i] - 1e-12) & (local[:, 0] <= edges[i + 1] + 1e-12)
        P = local[sel]
        if len(P) == 0:
            continue
        c = 0.5 * (P.min(axis=0) + P.max(axis=0))
        r = float(np.linalg.norm(P - c, axis=1).max())
        out.append((c0 + c @ Vt, r))
    return out


def fit_spheres(model: mujoco.MjModel, max_per_geom: int = 4, seed: int = 0) -> SphereSet:
    """Spheres covering every colliding geom of the robot model (contype or conaffinity set)."""
    if not 1 <= max_per_geom <= 16:
        raise InvalidInputError(f"max_per_geom must lie in [1, 16], got {max_per_geom}")
    rng = np.random.default_rng(seed)
    body, geom, center, radius = [], [], [], []
    q = np.zeros(4)
    for g in range(model.ngeom):
        if model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0:
            continue
        b = int(model.geom_bodyid[g])
        if b == 0:
            continue  # world geoms (floor) are not robot geometry
        R = np.zeros(9)
        q[:] = model.geom_quat[g]
        mujoco.mju_quat2Mat(R, q)
        R = R.reshape(3, 3)
        t = mujoco.mjtGeom(int(model.geom_type[g]))
        if t == mujoco.mjtGeom.mjGEOM_SPHERE:
            spheres = [(np.zeros(3), float(model.geom_size[g, 0]))]
        else:
            spheres = _cover(_geom_surface_points(model, g, rng), max_per_geom)
        for c, r in spheres:
            body.append(b)
            geom.append(g)
            center.append(model.geom_pos[g] + R @ c)
            radius.append(r)
    return SphereSet(np.array(body), np.array(geom), np.array(center), np.array(radius))


def _group(name: str) -> str:
    for h in Hand:
        if name.startswith(f"{h.value}_"):
            return "legs" if any(k in name for k in ("hip", "knee", "ankle")) else f"arm_{h.value}"
    return "torso" if name == g1.TORSO_BODY else "pelvis"


class _DistanceGrid:
    """Signed distance to a union of spheres, sampled on a grid, with an exact fall-back near the surface.

    ``query`` answers "is the point closer than ``reach`` to a sphere?" exactly as the sphere test would:
    the grid value at the nearest node differs from the true distance by at most the node's distance
    (the field is 1-Lipschitz), so only points within that band are computed exactly.
    """

    def __init__(self, centers: NDArray[np.float64], radii: NDArray[np.float64], margin: float, step: float):
        self.centers, self.radii = centers, radii
        self.lo = (centers - radii[:, None]).min(axis=0) - margin
        hi = (centers + radii[:, None]).max(axis=0) + margin
        self.step = step
        self.shape = np.ceil((hi - self.lo) / step).astype(int) + 1
        # Values are only needed up to ``margin`` (beyond it every query is "far"), so each sphere writes
        # only the nodes within radius + margin of its centre; the rest keep the cap.
        self.values = np.full(tuple(self.shape), margin + 2 * step)
        axes = [self.lo[k] + step * np.arange(self.shape[k]) for k in range(3)]
        for c, r in zip(centers, radii):
            a = np.maximum(np.floor((c - r - margin - self.lo) / step).astype(int) - 1, 0)
            b = np.minimum(np.ceil((c + r + margin - self.lo) / step).astype(int) + 2, self.shape)
            X, Y, Z = np.meshgrid(*(axes[k][a[k] : b[k]] - c[k] for k in range(3)), indexing="ij")
            d = np.sqrt(X * X + Y * Y + Z * Z) - r
            view = self.values[a[0] : b[0], a[1] : b[1], a[2] : b[2]]
            np.minimum(view, d, out=view)
        self.band = step * np.sqrt(3.0) / 2.0

    def closer_than(self, x: NDArray[np.float64], reach: NDArray[np.float64]) -> NDArray[np.bool_]:
        """(M,) whether each point x (M, 3) lies closer than reach (M,) to a sphere (signed distance)."""
        idx = np.rint((x - self.lo) / self.step).astype(int)
        inside = np.all((idx >= 0) & (idx < self.shape), axis=1)
        out = np.zeros(len(x), dtype=bool)
        k = np.flatnonzero(inside)  # outside the grid: farther than the margin from every sphere
        if k.size == 0:
            return out
        i = idx[k]
        v = self.values[i[:, 0], i[:, 1], i[:, 2]]
        r = reach[k]
        out[k[v < r - self.band]] = True
        unsure = k[np.abs(v - r) <= self.band]
        if unsure.size:
            d = np.linalg.norm(x[unsure, None] - self.centers[None], axis=2) - self.radii[None]
            out[unsure] = d.min(axis=1) < reach[unsure]
        return out


@lru_cache(maxsize=64)
def _grid(centers: tuple, radii: tuple, margin: float, step: float) -> _DistanceGrid:
    """Distance grids are shared by solvers that test the same partner spheres (cached by value)."""
    return _DistanceGrid(np.array(centers, dtype=float), np.array(radii, dtype=float), margin, step)


class SelfCollision:
    """Batched self-collision of one arm moved along a :class:`SerialChain`, the rest of the robot held.

    Every sphere is rigid in a frame the chain computes: the frame of its body's nearest ancestor on the
    chain's path, or the pelvis for bodies off it (legs). Bodies off the path keep the pose of
    ``q_body_ref`` (the idle arm, the legs; fingers open). Each moving sphere (the active arm's, and the
    torso's when the waist moves) is tested against the spheres rigid in the torso frame (torso, idle arm)
    and in the pelvis frame (pelvis, legs) through distance grids, one per distinct set of partners.
    ``clearance`` (m) is added to every pair.
    """

    def __init__(
        self,
        robot: RobotModel,
        chain: SerialChain,
        hand: Hand,
        q_body_ref: NDArray[np.float64] | None = None,
        clearance: float = 0.0,
        spheres: SphereSet | None = None,
        reference_slack: float = 0.005,
        grid_step: float = 0.01,
    ):
        if not (np.isfinite(clearance) and 0.0 <= clearance <= 0.1):
            raise InvalidInputError(f"clearance must lie in [0, 0.1] m, got {clearance}")
        m = robot.model
        self.hand = Hand(hand)
        self.clearance = float(clearance)
        s = spheres if spheres is not None else fit_spheres(m)
        q_ref = g1.default_body_pose() if q_body_ref is None else np.asarray(q_body_ref, dtype=float)
        data = mujoco.MjData(m)
        data.qpos[:] = 0.0
        data.qpos[robot.free_qpos + 3] = 1.0
        data.qpos[robot.body.qpos] = q_ref
        mujoco.mj_kinematics(m, data)
        on_path = set(chain.path_bodies)
        torso = robot.torso_body
        if torso not in on_path:
            raise InvalidInputError("the chain must pass through the torso")

        def anchor(b: int) -> int:
            while b not in on_path and b != robot.pelvis_body and b != 0:
                b = int(m.body_parentid[b])
            return b if b in on_path else -1  # -1: the pelvis frame (static)

        anchors = np.array([anchor(int(b)) for b in s.body])
        world = np.array([data.xpos[b] + data.xmat[b].reshape(3, 3) @ c for b, c in zip(s.body, s.center)])
        local = np.empty_like(world)
        for i, a in enumerate(anchors):
            local[i] = world[i] if a < 0 else data.xmat[a].reshape(3, 3).T @ (world[i] - data.xpos[a])
        names = {int(b): m.body(int(b)).name for b in set(s.body)}
        groups = np.array([_group(names[int(b)]) for b in s.body])
        active = f"arm_{self.hand.value}"
        has_geom = set(int(b) for b in s.body)

        def collapsed_parent(b: int) -> int:
            p = int(m.body_parentid[b])
            while p != 0 and p not in has_geom:
                p = int(m.body_parentid[p])
            return p

        geoms = sorted(set(int(g) for g in s.geom))
        members = {g: np.flatnonzero(s.geom == g) for g in geoms}

        def excluded(ga: int, gb: int) -> bool:
            ba, bb = int(s.body[members[ga][0]]), int(s.body[members[gb][0]])
            if collapsed_parent(ba) == bb or collapsed_parent(bb) == ba:
                return True  # adjacent links
            ia, ib = members[ga], members[gb]
            d = np.linalg.norm(world[ia][:, None] - world[ib][None], axis=2)
            return bool(np.any(d < s.radius[ia][:, None] + s.radius[ib][None] + clearance + reference_slack))

        waist_moves = any(n in chain.names for n in g1.WAIST_JOINTS)
        moving = [i for i in range(len(s)) if groups[i] == active]
        if waist_moves:
            moving += [i for i in range(len(s)) if groups[i] == "torso"]
        frames = {
            torso: [j for j in range(len(s)) if anchors[j] == torso and groups[j] != active],
            -1: [j for j in range(len(s)) if anchors[j] < 0],
        }
        max_r = float(s.radius[moving].max()) if moving else 0.0
        margin = max_r + self.clearance + 2 * grid_step
        grids: dict[tuple[int, tuple[int, ...]], _DistanceGrid] = {}
        self._tests: list[tuple[int, NDArray[np.int_], _DistanceGrid]] = []  # (target frame, moving spheres, grid)
        plan: dict[tuple[int, tuple[int, ...]], list[int]] = {}
        self.pair_names: set[tuple[str, str]] = set()
        for i in moving:
            gi = int(s.geom[i])
            for frame, partners in frames.items():
                if frame == anchors[i] or (frame == torso and groups[i] == "torso"):
                    continue
                keep = []
                for j in partners:
                    a, b = groups[i], groups[j]
                    if a == b or not (active in (a, b) or {a, b} == {"torso", "legs"}):
                        continue
                    if excluded(gi, int(s.geom[j])):
                        continue
                    keep.append(j)
                    self.pair_names.add((names[int(s.body[i])], names[int(s.body[j])]))
                if keep:
                    plan.setdefault((frame, tuple(keep)), []).append(i)
        self._moving = np.array(moving, dtype=int)
        col = {i: c for c, i in enumerate(moving)}
        for key, mov in plan.items():
            frame, partners = key
            idx = np.array(partners)
            grids[key] = _grid(
                tuple(map(tuple, np.round(local[idx], 9))),
                tuple(np.round(s.radius[idx], 9)),
                round(margin, 9),
                grid_step,
            )
            self._tests.append((frame, np.array([col[i] for i in mov]), grids[key]))
        self._by_anchor = [
            (int(a), np.flatnonzero(anchors[self._moving] == a)) for a in sorted(set(anchors[self._moving]))
        ]
        if any(a < 0 for a, _ in self._by_anchor):
            raise InvalidInputError("a moving sphere is not carried by the chain")
        self._anchor, self._local, self._radius = anchors, local, s.radius
        self._torso = torso
        self.num_spheres = len(s)
        # for the "deep inside the body" pre-check: the palm site's body, the site's local position, the
        # torso frame of the reference pose (static when the waist is locked)
        self._waist_moves = waist_moves
        self._palm_body = int(chain.path_bodies[-1])
        site = m.site(g1.PALM_SITE[self.hand]).id
        self._palm_local = m.site_pos[site].copy() if int(m.site_bodyid[site]) == self._palm_body else None
        self._torso_R, self._torso_p = data.xmat[torso].reshape(3, 3).copy(), data.xpos[torso].copy()

    def surely_colliding(self, points: NDArray[np.float64], tolerance: float) -> NDArray[np.bool_]:
        """(N,) True for palm targets (pelvis frame) that every configuration putting the palm within
        ``tolerance`` of them brings into self-collision: a hand sphere rigid with the palm (its centre d
        from the palm site) would overlap a static partner sphere, since |c − c_j| ≤ d + tolerance + |p − c_j|.
        Partners are static in the pelvis frame (legs, pelvis) and, with the waist locked, in the torso."""
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        out = np.zeros(len(pts), dtype=bool)
        if self._palm_local is None:
            return out
        for frame, cols, grid in self._tests:
            if frame >= 0 and self._waist_moves:
                continue  # the torso moves with the waist: not static
            x = pts if frame < 0 else (pts - self._torso_p) @ self._torso_R
            for col in cols:
                i = self._moving[col]
                if int(self._anchor[i]) != self._palm_body:
                    continue
                d = float(np.linalg.norm(self._local[i] - self._palm_local))
                reach = self._radius[i] + self.clearance - d - tolerance  # need |p − c_j| < reach + r_j
                if reach <= 0:
                    continue
                out |= grid.closer_than(x, np.full(len(x), reach))
        return out

    def in_collision(self, fk: ChainFK) -> NDArray[np.bool_]:
        """(N,) True where a moving sphere comes closer than ``clearance`` to a checked partner sphere.

        ``fk`` must come from ``chain.fk(q, bodies=True)`` of the chain this check was built for."""
        N = fk.p.shape[0]
        hit = np.zeros(N, dtype=bool)
        mov = self._moving
        X = np.empty((N, len(mov), 3))  # moving sphere centres in the pelvis frame
        for a, sel in self._by_anchor:
            C = self._local[mov[sel]]  # (S, 3): one GEMM, (N·3, 3) @ (3, S)
            X[:, sel] = (fk.body_R[a].reshape(N * 3, 3) @ C.T).reshape(N, 3, len(sel)).transpose(0, 2, 1)
            X[:, sel] += fk.body_p[a][:, None]
        frames = {-1: X}
        if any(f >= 0 for f, _, _ in self._tests):
            t = self._torso
            frames[t] = np.matmul(X - fk.body_p[t][:, None], fk.body_R[t])  # Rᵀ(x − p) per sphere
        for frame, cols, grid in self._tests:
            P = frames[frame][:, cols].reshape(-1, 3)
            reach = np.tile(self._radius[mov[cols]] + self.clearance, N)
            hit |= grid.closer_than(P, reach).reshape(N, len(cols)).any(axis=1)
        return hit
