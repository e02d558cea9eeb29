"""A vectorised serial chain taken from the MuJoCo model's kinematic tree: batched FK and Jacobians.

The batched IK (``batched_ik``) and the workspace analysis solve hundreds of thousands of palm targets at
once; MuJoCo's FK runs one configuration per call, so the chain from the pelvis (the base, at the identity)
to a palm site is rebuilt here as constant transforms and 1-DoF joints and evaluated for N configurations
per NumPy call. Joints of the model that are not chosen as variables are folded in at fixed values, so the
same model yields the 17-DoF (waist + arm) and the 14-DoF (waist locked) problems. Virtual joints may be
prepended to let the base move (the reach command's relaxation, ``batched_ik.quick_reachability``).
Tests compare positions and Jacobians with :class:`hero.kinematics.fk.Kinematics`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hero.errors import InvalidInputError
from hero.geometry import matrix_from_quat, skew
from hero.robot import g1
from hero.robot.model import RobotModel

HINGE, SLIDE = "hinge", "slide"


def axis_rotation(axis: ArrayLike, angle: float) -> NDArray[np.float64]:
    """Rotation by ``angle`` about the unit ``axis`` (Rodrigues)."""
    a = np.asarray(axis, dtype=float)
    K = skew(a / np.linalg.norm(a))
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * K @ K


@dataclass(frozen=True)
class VirtualJoint:
    """A joint not in the model, placed before the first model body (e.g. the base's height)."""

    name: str
    kind: str  # HINGE or SLIDE
    axis: tuple[float, float, float]
    lower: float
    upper: float

    def __post_init__(self) -> None:
        if self.kind not in (HINGE, SLIDE):
            raise InvalidInputError(f"virtual joint {self.name!r}: kind must be {HINGE!r} or {SLIDE!r}")
        if not (np.isfinite(self.lower) and np.isfinite(self.upper) and self.lower <= self.upper):
            raise InvalidInputError(
                f"virtual joint {self.name!r}: need finite lower ≤ upper, got {self.lower, self.upper}"
            )
        if np.linalg.norm(self.axis) < 1e-9:
            raise InvalidInputError(f"virtual joint {self.name!r}: axis must be non-zero")


@dataclass(frozen=True)
class _Step:
    """One element of the chain: a constant transform (``var < 0`` and no axis) or a 1-DoF joint."""

    R: NDArray[np.float64] | None = None  # constant rotation
    p: NDArray[np.float64] | None = None  # constant translation
    var: int = -1  # index of the variable for a joint
    kind: str = HINGE
    axis: NDArray[np.float64] | None = None  # unit axis in the current frame
    center: NDArray[np.float64] | None = None  # a point on a hinge axis in the current frame
    body: int = -1  # model body whose frame is complete after this step (-1: none)


@dataclass(frozen=True)
class ChainFK:
    """Batched FK result: end-effector pose, the Jacobian if asked, and the frames of the path bodies."""

    p: NDArray[np.float64]  # (N, 3)
    R: NDArray[np.float64]  # (N, 3, 3)
    jacobian: NDArray[np.float64] | None  # (N, 6, n): linear rows, then angular rows
    body_R: dict[int, NDArray[np.float64]]  # body id -> (N, 3, 3)
    body_p: dict[int, NDArray[np.float64]]  # body id -> (N, 3)


class SerialChain:
    """The path from the pelvis to a site of the robot model with chosen joints as variables.

    ``variables`` names model joints (hinges) that become the chain's variables, in that order, after any
    ``virtual`` joints; every other joint on the path is held at its value in ``q_body_fixed`` (29-vector,
    BODY_JOINTS order; default pose when omitted). Frames are the pelvis frame. ``body_offsets`` (body name →
    added position in its parent, m) and ``site_offset`` change the chain's geometry, as a kinematic calibration
    does (``estimation.chain``).
    """

    def __init__(
        self,
        robot: RobotModel,
        site: str,
        variables: Sequence[str],
        q_body_fixed: ArrayLike | None = None,
        virtual: Sequence[VirtualJoint] = (),
        body_offsets: Mapping[str, ArrayLike] | None = None,
        site_offset: ArrayLike | None = None,
    ):
        m = robot.model
        self.robot = robot
        try:
            site_id = m.site(site).id
        except KeyError as exc:
            raise InvalidInputError(f"robot model has no site {site!r}") from exc
        q_fixed = g1.default_body_pose() if q_body_fixed is None else np.asarray(q_body_fixed, dtype=float)
        if q_fixed.shape != (g1.NUM_BODY_JOINTS,):
            raise InvalidInputError(f"q_body_fixed must have shape ({g1.NUM_BODY_JOINTS},), got {q_fixed.shape}")
        fixed_value = dict(zip(g1.BODY_JOINTS, q_fixed))
        names = list(variables)
        if len(set(names)) != len(names):
            raise InvalidInputError(f"variables repeat a joint: {names}")
        self.virtual = tuple(virtual)
        self.names: tuple[str, ...] = tuple(v.name for v in self.virtual) + tuple(names)
        var_of = {n: len(self.virtual) + i for i, n in enumerate(names)}
        steps: list[_Step] = [
            _Step(var=i, kind=v.kind, axis=np.asarray(v.axis, float) / np.linalg.norm(v.axis), center=np.zeros(3))
            for i, v in enumerate(self.virtual)
        ]
        path = []
        b = int(m.site_bodyid[site_id])
        while b != robot.pelvis_body:
            if b == 0:
                raise InvalidInputError(f"site {site!r} is not below the pelvis")
            path.append(b)
            b = int(m.body_parentid[b])
        found: set[str] = set()
        offsets = {m.body(name).id: np.asarray(v, float) for name, v in (body_offsets or {}).items()}
        for b in reversed(path):
            steps.append(_Step(R=matrix_from_quat(m.body_quat[b]), p=m.body_pos[b] + offsets.get(b, 0.0)))
            joints = [j for j in range(m.njnt) if m.jnt_bodyid[j] == b]
            for j in joints:
                name = m.joint(j).name
                jt = mujoco.mjtJoint(int(m.jnt_type[j]))
                if jt not in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE):
                    raise InvalidInputError(f"joint {name!r} on the chain is neither a hinge nor a slide")
                kind = HINGE if jt == mujoco.mjtJoint.mjJNT_HINGE else SLIDE
                axis, center = m.jnt_axis[j].copy(), m.jnt_pos[j].copy()
                if name in var_of:
                    steps.append(_Step(var=var_of[name], kind=kind, axis=axis, center=center))
                    found.add(name)
                else:
                    v = float(fixed_value.get(name, 0.0))
                    if kind == HINGE:
                        R = axis_rotation(axis, v)
                        steps.append(_Step(R=R, p=center - R @ center))
                    else:
                        steps.append(_Step(R=np.eye(3), p=axis * v))
            steps.append(_Step(R=np.eye(3), p=np.zeros(3), body=b))
        missing = set(names) - found
        if missing:
            raise InvalidInputError(f"joints {sorted(missing)} are not on the path from the pelvis to {site!r}")
        d_site = np.zeros(3) if site_offset is None else np.asarray(site_offset, float)
        steps.append(_Step(R=matrix_from_quat(m.site_quat[site_id]), p=m.site_pos[site_id] + d_site))
        self._steps = self._merge(steps)
        self.path_bodies: tuple[int, ...] = tuple(reversed(path))
        self.n = len(self.names)
        jid = [m.joint(n).id for n in names]
        lo = [v.lower for v in self.virtual] + [float(m.jnt_range[j, 0]) for j in jid]
        hi = [v.upper for v in self.virtual] + [float(m.jnt_range[j, 1]) for j in jid]
        self.lower = np.array(lo, dtype=float)
        self.upper = np.array(hi, dtype=float)
        self._identity = [s.var < 0 and not np.any(s.p) and np.allclose(s.R, np.eye(3)) for s in self._steps]
        self._K = {i: skew(s.axis) for i, s in enumerate(self._steps) if s.var >= 0 and s.kind == HINGE}
        self._K2 = {i: K @ K for i, K in self._K.items()}

    @staticmethod
    def _merge(steps: list[_Step]) -> list[_Step]:
        """Fuse runs of constant transforms (keeping body markers) so each FK does one product per run."""
        out: list[_Step] = []
        for s in steps:
            if s.var < 0 and out and out[-1].var < 0 and out[-1].body < 0:
                prev = out[-1]
                out[-1] = _Step(R=prev.R @ s.R, p=prev.p + prev.R @ s.p, body=s.body)
            else:
                out.append(s)
        return out

    def check_q(self, q: ArrayLike) -> NDArray[np.float64]:
        q = np.asarray(q, dtype=float)
        if q.ndim == 1:
            q = q[None]
        if q.ndim != 2 or q.shape[1] != self.n:
            raise InvalidInputError(f"q must have shape (N, {self.n}), got {q.shape}")
        return q

    def fk(self, q: ArrayLike, jacobian: bool = False, bodies: bool = False) -> ChainFK:
        """End-effector pose (and (N, 6, n) Jacobian, and path-body frames) of N configurations (N, n)."""
        q = self.check_q(q)
        N = q.shape[0]
        R = np.broadcast_to(np.eye(3), (N, 3, 3)).copy()
        p = np.zeros((N, 3))
        axes = np.zeros((N, 3, self.n)) if jacobian else None
        points = np.zeros((N, 3, self.n)) if jacobian else None
        kinds = [HINGE] * self.n
        body_R: dict[int, NDArray[np.float64]] = {}
        body_p: dict[int, NDArray[np.float64]] = {}
        flat = lambda A: A.reshape(N * 3, 3)  # noqa: E731 - (N,3,3) @ constant as one GEMM
        for i, s in enumerate(self._steps):
            if s.var < 0:
                if not self._identity[i]:
                    p = p + (flat(R) @ s.p).reshape(N, 3)
                    R = (flat(R) @ s.R).reshape(N, 3, 3)
                if s.body >= 0 and bodies:
                    body_R[s.body] = R
                    body_p[s.body] = p
                continue
            v = q[:, s.var]
            kinds[s.var] = s.kind
            if s.kind == SLIDE:
                a_w = (flat(R) @ s.axis).reshape(N, 3)
                if jacobian:
                    axes[:, :, s.var] = a_w
                p = p + a_w * v[:, None]
                continue
            c_w = p + (flat(R) @ s.center).reshape(N, 3) if np.any(s.center) else p
            if jacobian:
                axes[:, :, s.var] = (flat(R) @ s.axis).reshape(N, 3)
                points[:, :, s.var] = c_w
            sn, cs = np.sin(v)[:, None, None], (1.0 - np.cos(v))[:, None, None]
            RK = (flat(R) @ self._K[i]).reshape(N, 3, 3)
            RK2 = (flat(R) @ self._K2[i]).reshape(N, 3, 3)
            R_new = R + sn * RK + cs * RK2
            if np.any(s.center):  # rotation about an axis through ``center``: p += R c − R_new c
                p = p + ((R - R_new) @ s.center)
            R = R_new
        J = None
        if jacobian:
            J = np.zeros((N, 6, self.n))
            for k in range(self.n):
                a = axes[:, :, k]
                if kinds[k] == SLIDE:
                    J[:, :3, k] = a
                else:
                    d = p - points[:, :, k]
                    J[:, 0, k] = a[:, 1] * d[:, 2] - a[:, 2] * d[:, 1]
                    J[:, 1, k] = a[:, 2] * d[:, 0] - a[:, 0] * d[:, 2]
                    J[:, 2, k] = a[:, 0] * d[:, 1] - a[:, 1] * d[:, 0]
                    J[:, 3:, k] = a
        return ChainFK(p=p, R=R, jacobian=J, body_R=body_R, body_p=body_p)

    def clip(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.clip(q, self.lower, self.upper)

    def random_q(self, n: int, rng: np.random.Generator) -> NDArray[np.float64]:
        """``n`` configurations uniform in the joint box."""
        return rng.uniform(self.lower, self.upper, size=(n, self.n))

    def reach_radius(self, from_body: int, to_body: int | None = None) -> float:
        """An upper bound on the distance from the origin of ``from_body`` (a path body, or the pelvis) to
        the site (or to the origin of the path body ``to_body``), over every value of the joints between:
        the sum of the constant offsets (triangle inequality).

        Valid for hinges whose axes pass through their body origins (``center`` = 0; true for the G1)."""
        root = self.robot.pelvis_body
        for b in (from_body,) + (() if to_body is None else (to_body,)):
            if b not in self.path_bodies and b != root:
                raise InvalidInputError(f"body {b} is not on the chain")
        total, on = 0.0, from_body == root
        for s in self._steps:
            if on:
                if s.var >= 0 and (s.kind == SLIDE or np.any(s.center)):
                    raise InvalidInputError("reach_radius needs hinges through their body origins")
                if s.var < 0:
                    total += float(np.linalg.norm(s.p))
                if to_body is not None and s.body == to_body:
                    return total
            if s.body == from_body:
                on = True
        if to_body is not None:
            raise InvalidInputError(f"body {to_body} does not follow body {from_body} on the chain")
        return total
