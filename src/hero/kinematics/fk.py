"""Analytical forward kinematics of the nominal G1: palms, soles, centre of mass and palm Jacobians.

This is the paper's "analytical FK" (§3, the FK baseline of Table 6): MuJoCo's kinematics of the nominal
model with the pelvis placed at the identity, so every result is expressed in the pelvis (base) frame.
It keeps its own ``MjData`` and never touches a plant's state. Only ``mj_kinematics`` (and ``mj_comPos``
for Jacobians) run, so one palm FK call costs tens of microseconds.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hero.errors import InvalidInputError
from hero.geometry import make_pose, matrix_from_quat
from hero.kinematics.serial_chain import SerialChain
from hero.robot import g1
from hero.robot.g1 import Hand, Side
from hero.robot.model import RobotModel, standing_base_pose


def _check_q_body(q_body: ArrayLike) -> NDArray[np.float64]:
    q = np.asarray(q_body, dtype=float)
    if q.shape != (g1.NUM_BODY_JOINTS,):
        raise InvalidInputError(f"q_body must have shape ({g1.NUM_BODY_JOINTS},), got {q.shape}")
    if not np.all(np.isfinite(q)):
        raise InvalidInputError("q_body must be finite")
    return q


def _check_pose(T: ArrayLike, name: str) -> NDArray[np.float64]:
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise InvalidInputError(f"{name} must be a finite 4x4 pose, got shape {T.shape}")
    return T


@dataclass(frozen=True)
class WholeBodyPose:
    """Palms, soles (4×4) and the centre of mass (3,) of one configuration, all in one frame."""

    palms: dict[Hand, NDArray[np.float64]]
    soles: dict[Side, NDArray[np.float64]]
    com: NDArray[np.float64]
    pelvis: NDArray[np.float64]


class Kinematics:
    """FK and Jacobians of the nominal G1 in the pelvis frame, w.r.t. the 29 body joints.

    ``q_body`` is always the 29-vector in :data:`hero.robot.g1.BODY_JOINTS` order; finger joints stay
    at zero (open hands) unless :meth:`set_hand_pose` changes them.
    """

    def __init__(self, robot: RobotModel | None = None):
        self.robot = robot if robot is not None else RobotModel.load()
        self.model = self.robot.model
        self._data = mujoco.MjData(self.model)
        self._scratch: mujoco.MjData | None = None
        self._data.qpos[:] = 0.0
        self._data.qpos[self.robot.free_qpos + 3] = 1.0  # pelvis at the identity
        self._q_cached: bytes | None = None  # the q_body of the last kinematics pass
        self._com_pos_done = False
        self._mass = self.model.body_mass.copy()
        self._total_mass = float(self._mass.sum())
        self._upper_dof = self.robot.upper.dof
        self._jacp = np.zeros((3, self.model.nv))
        self._jacr = np.zeros((3, self.model.nv))
        # vectorised palm FK along waist + arm (for many configurations at once)
        self._palm_chain_joints = {h: g1.WAIST_JOINTS + g1.ARM_JOINTS[h] for h in Hand}
        self._palm_chain = {
            h: SerialChain(self.robot, g1.PALM_SITE[h], names) for h, names in self._palm_chain_joints.items()
        }
        self._palm_chain_index = {
            h: np.array([g1.BODY_JOINTS.index(n) for n in names]) for h, names in self._palm_chain_joints.items()
        }

    # ------------------------------------------------------------------ state
    def set_hand_pose(self, hand: Hand, q_hand: ArrayLike) -> None:
        """Finger joints (7, HAND_JOINTS order) used by every later call (they move the CoM slightly)."""
        q = np.asarray(q_hand, dtype=float)
        if q.shape != (7,) or not np.all(np.isfinite(q)):
            raise InvalidInputError(f"q_hand must be 7 finite values, got shape {q.shape}")
        self._data.qpos[self.robot.hands[hand].qpos] = q
        self._q_cached = None

    def _update(self, q_body: ArrayLike, com_pos: bool = False) -> mujoco.MjData:
        q = _check_q_body(q_body)
        d = self._data
        key = q.tobytes()
        if key != self._q_cached:
            self.robot.body.write_qpos(d.qpos, q)
            mujoco.mj_kinematics(self.model, d)
            self._q_cached = key
            self._com_pos_done = False
        if com_pos and not self._com_pos_done:
            mujoco.mj_comPos(self.model, d)
            self._com_pos_done = True
        return d

    def _site_pose(self, site_id: int) -> NDArray[np.float64]:
        T = np.eye(4)
        T[:3, :3] = self._data.site_xmat[site_id].reshape(3, 3)
        T[:3, 3] = self._data.site_xpos[site_id]
        return T

    # ------------------------------------------------------------------ FK in the pelvis frame
    def T_pelvis_palm(self, hand: Hand, q_body: ArrayLike) -> NDArray[np.float64]:
        """The palm site's pose in the pelvis frame."""
        self._update(q_body)
        return self._site_pose(self.robot.palm_site[hand])

    def T_pelvis_palm_batch(self, hand: Hand, q_body: ArrayLike) -> NDArray[np.float64]:
        """(N, 4, 4) palm poses in the pelvis frame for (N, 29) configurations, vectorised along the palm's
        chain (waist and arm joints); the same poses as :meth:`T_pelvis_palm` to rounding."""
        q = np.asarray(q_body, dtype=float)
        if q.ndim != 2 or q.shape[1] != g1.NUM_BODY_JOINTS or not np.all(np.isfinite(q)):
            raise InvalidInputError(f"q_body must be finite with shape (N, {g1.NUM_BODY_JOINTS}), got {q.shape}")
        fk = self._palm_chain[hand].fk(q[:, self._palm_chain_index[hand]])
        T = np.broadcast_to(np.eye(4), (len(q), 4, 4)).copy()
        T[:, :3, :3], T[:, :3, 3] = fk.R, fk.p
        return T

    def T_pelvis_body(self, body: str, q_body: ArrayLike) -> NDArray[np.float64]:
        """A body's frame in the pelvis frame (e.g. ``torso_link``, which carries the head camera)."""
        self._update(q_body)
        try:
            b = self.model.body(body).id
        except KeyError:
            raise InvalidInputError(f"the robot model has no body {body!r}") from None
        T = np.eye(4)
        T[:3, :3] = self._data.xmat[b].reshape(3, 3)
        T[:3, 3] = self._data.xpos[b]
        return T

    def T_pelvis_sole(self, side: Side, q_body: ArrayLike) -> NDArray[np.float64]:
        """The sole site's pose (bottom centre of the box foot) in the pelvis frame."""
        self._update(q_body)
        return self._site_pose(self.robot.sole_site[side])

    def com_in_pelvis(self, q_body: ArrayLike) -> NDArray[np.float64]:
        """Whole-robot centre of mass in the pelvis frame."""
        d = self._update(q_body)
        return self._mass @ d.xipos / self._total_mass

    @property
    def total_mass(self) -> float:
        return self._total_mass

    # ------------------------------------------------------------------ Jacobians
    def palm_jacobian_body(self, hand: Hand, q_body: ArrayLike) -> NDArray[np.float64]:
        """(6, 29) palm Jacobian in the pelvis frame w.r.t. the 29 body joints; rows: linear, angular."""
        self._update(q_body, com_pos=True)
        mujoco.mj_jacSite(self.model, self._data, self._jacp, self._jacr, self.robot.palm_site[hand])
        dof = self.robot.body.dof
        return np.vstack([self._jacp[:, dof], self._jacr[:, dof]])

    def palm_jacobian(self, hand: Hand, q_body: ArrayLike) -> NDArray[np.float64]:
        """(6, 17) palm Jacobian in the pelvis frame w.r.t. the upper-body joints (waist + both arms).

        Rows are the palm's linear velocity, then its angular velocity, both in pelvis coordinates.
        """
        return self.palm_jacobian_body(hand, q_body)[:, g1.UPPER_BODY_SLICE]

    # ------------------------------------------------------------------ helpers in another frame
    def whole_body_pose(self, q_body: ArrayLike, T_heading_pelvis: ArrayLike) -> WholeBodyPose:
        """Palms, soles and CoM in the heading frame for a pelvis placed at ``T_heading_pelvis``."""
        T_hp = _check_pose(T_heading_pelvis, "T_heading_pelvis")
        self._update(q_body)
        palms = {h: T_hp @ self._site_pose(self.robot.palm_site[h]) for h in Hand}
        soles = {s: T_hp @ self._site_pose(self.robot.sole_site[s]) for s in Side}
        com = T_hp[:3, :3] @ self.com_in_pelvis(q_body) + T_hp[:3, 3]
        return WholeBodyPose(palms=palms, soles=soles, com=com, pelvis=T_hp.copy())

    def standing_pelvis_pose(self, q_body: ArrayLike | None = None) -> NDArray[np.float64]:
        """T_heading_pelvis of a robot standing in ``q_body`` (default pose when omitted) with both soles flat on
        z = 0 and the heading origin midway between the ankles (as the plant's reset; ``standing_base_pose``)."""
        q = g1.default_body_pose() if q_body is None else _check_q_body(q_body)
        if self._scratch is None:
            self._scratch = mujoco.MjData(self.model)
        quat, pos = standing_base_pose(self.robot, self._scratch, q)
        return make_pose(matrix_from_quat(quat), pos)
