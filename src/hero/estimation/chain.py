"""Batched forward kinematics of one serial chain of the G1 (pelvis → … → a site), with geometric
parameters that a kinematic calibration can change: joint offsets, body (link) offsets, the site offset.

With all parameters zero it equals :class:`hero.kinematics.fk.Kinematics` (MuJoCo's FK of the nominal
model) to numerical precision; a test checks that. It exists because a least-squares calibration evaluates
FK over thousands of samples for every parameter perturbation, which MuJoCo's one-pose-at-a-time
``mj_kinematics`` makes slow. :class:`hero.kinematics.serial_chain.SerialChain` is the general batched FK
(with Jacobians, fixed joints and virtual base joints) of the IK; this one adds the calibration parameters.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from hero.errors import InvalidInputError
from hero.geometry import matrix_from_quat
from hero.robot import g1
from hero.robot.model import RobotModel


@lru_cache(maxsize=1)
def _nominal_robot() -> RobotModel:
    return RobotModel.load()


def axis_rotations(axis: NDArray, angle: NDArray) -> NDArray:
    """(N, 3, 3) rotations by ``angle`` (N,) about a unit ``axis`` (3,), Rodrigues' formula."""
    k = np.asarray(axis, float)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3) + s * K + (1 - c) * (K @ K)


@dataclass(frozen=True)
class ChainParameters:
    """Geometric corrections: joint offsets (n_joints,) rad, body offsets (n_joints, 3) m, site offset (3,) m."""

    joint_offset: NDArray
    body_offset: NDArray
    site_offset: NDArray

    @property
    def vector(self) -> NDArray:
        return np.concatenate([self.joint_offset, self.body_offset.ravel(), self.site_offset])


class CalibratedChain:
    """The chain from the pelvis through ``joints`` (in order, each moving the next body) to ``site``."""

    def __init__(self, joints: tuple[str, ...], site: str, robot: RobotModel | None = None):
        robot = robot or _nominal_robot()
        m = robot.model
        self.joints = tuple(joints)
        self.body_pos, self.body_R, self.axis = [], [], []
        parent = m.body(g1.PELVIS_BODY).id
        for name in joints:
            j = m.joint(name)
            b = int(m.jnt_bodyid[j.id])
            if int(m.body_parentid[b]) != parent:
                raise InvalidInputError(f"joint {name!r} does not continue the chain at body {m.body(parent).name!r}")
            if np.any(m.jnt_pos[j.id] != 0):
                raise InvalidInputError(f"joint {name!r} is not at its body's origin; the chain assumes it is")
            self.body_pos.append(m.body_pos[b].copy())
            self.body_R.append(matrix_from_quat(m.body_quat[b]))
            self.axis.append(m.jnt_axis[j.id].copy())
            parent = b
        s = m.site(site)
        if int(m.site_bodyid[s.id]) != parent:
            raise InvalidInputError(f"site {site!r} is not on the chain's last body")
        self.site_pos = m.site_pos[s.id].copy()
        self.site_R = matrix_from_quat(m.site_quat[s.id])
        self.n = len(joints)
        self.n_params = self.n + 3 * self.n + 3

    def zero(self) -> ChainParameters:
        return ChainParameters(np.zeros(self.n), np.zeros((self.n, 3)), np.zeros(3))

    def unpack(self, x: NDArray) -> ChainParameters:
        x = np.asarray(x, float)
        if x.shape != (self.n_params,):
            raise InvalidInputError(f"expected {self.n_params} chain parameters, got shape {x.shape}")
        n = self.n
        return ChainParameters(x[:n], x[n:4 * n].reshape(n, 3), x[4 * n:])

    def forward(self, q: NDArray, params: ChainParameters | None = None) -> NDArray:
        """(N, 4, 4) site poses in the pelvis frame for joint angles ``q`` (N, n_joints)."""
        q = np.atleast_2d(np.asarray(q, float))
        if q.shape[1] != self.n:
            raise InvalidInputError(f"expected joint angles of shape (N, {self.n}), got {q.shape}")
        p = params or self.zero()
        N = q.shape[0]
        R = np.broadcast_to(np.eye(3), (N, 3, 3)).copy()
        t = np.zeros((N, 3))
        for i in range(self.n):
            t = t + R @ (self.body_pos[i] + p.body_offset[i])
            R = R @ self.body_R[i] @ axis_rotations(self.axis[i], q[:, i] + p.joint_offset[i])
        T = np.zeros((N, 4, 4))
        T[:, :3, 3] = t + R @ (self.site_pos + p.site_offset)
        T[:, :3, :3] = R @ self.site_R
        T[:, 3, 3] = 1.0
        return T


def arm_state(q_body: NDArray, hand: g1.Hand) -> NDArray:
    """x ∈ R¹⁰: waist then the hand's arm, from (…, 29) encoder vectors."""
    q = np.asarray(q_body, float)
    return np.concatenate([q[..., g1.WAIST_SLICE], q[..., g1.ARM_SLICE[hand]]], axis=-1)


def leg_state(q_body: NDArray, leg: g1.Hand) -> NDArray:
    """y ∈ R⁶: the leg's six joints."""
    q = np.asarray(q_body, float)
    return q[..., 0:6] if leg is g1.Hand.LEFT else q[..., 6:12]


def arm_chain(hand: g1.Hand, robot: RobotModel | None = None) -> CalibratedChain:
    """Pelvis → waist (3) → arm (7) → palm site: the paper's η input x ∈ R¹⁰ (§3.2)."""
    return CalibratedChain(g1.WAIST_JOINTS + g1.ARM_JOINTS[hand], g1.PALM_SITE[hand], robot)


def leg_chain(leg: g1.Hand, robot: RobotModel | None = None) -> CalibratedChain:
    """Pelvis → leg (6) → sole site: the paper's leg state y ∈ R⁶ (§3.2)."""
    return CalibratedChain(g1.LEG_JOINTS[leg], g1.FOOT_SITE[leg], robot)
