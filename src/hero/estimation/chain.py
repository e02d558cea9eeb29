"""The serial chains of the paper's learned models and of kinematic calibration, with the geometric parameters a
calibration may change: joint offsets, body (link) offsets, the site offset.

The forward kinematics is :class:`hero.kinematics.serial_chain.SerialChain` (batched, in NumPy); this module names
the chains (pelvis → waist → arm → palm, pelvis → leg → sole) and maps a calibration's parameter vector onto them.
With all parameters zero a chain equals :class:`hero.kinematics.fk.Kinematics` to numerical precision.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from hero.errors import InvalidInputError
from hero.kinematics.serial_chain import SerialChain
from hero.robot import g1
from hero.robot.model import RobotModel


@lru_cache(maxsize=1)
def _nominal_robot() -> RobotModel:
    return RobotModel.load()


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
        self.robot = robot or _nominal_robot()
        m = self.robot.model
        self.joints = tuple(joints)
        self.site = site
        parent = m.body(g1.PELVIS_BODY).id
        self.bodies: list[str] = []
        for name in joints:
            j = m.joint(name)
            b = int(m.jnt_bodyid[j.id])
            if int(m.body_parentid[b]) != parent:
                raise InvalidInputError(f"joint {name!r} does not continue the chain at body {m.body(parent).name!r}")
            if np.any(m.jnt_pos[j.id] != 0):
                raise InvalidInputError(f"joint {name!r} is not at its body's origin; the chain assumes it is")
            self.bodies.append(m.body(b).name)
            parent = b
        if int(m.site_bodyid[m.site(site).id]) != parent:
            raise InvalidInputError(f"site {site!r} is not on the chain's last body")
        self.n = len(joints)
        self.n_params = self.n + 3 * self.n + 3
        self._nominal = SerialChain(self.robot, site, self.joints)

    def zero(self) -> ChainParameters:
        return ChainParameters(np.zeros(self.n), np.zeros((self.n, 3)), np.zeros(3))

    def unpack(self, x: NDArray) -> ChainParameters:
        x = np.asarray(x, float)
        if x.shape != (self.n_params,):
            raise InvalidInputError(f"expected {self.n_params} chain parameters, got shape {x.shape}")
        n = self.n
        return ChainParameters(x[:n], x[n : 4 * n].reshape(n, 3), x[4 * n :])

    def forward(self, q: NDArray, params: ChainParameters | None = None) -> NDArray:
        """(N, 4, 4) site poses in the pelvis frame for joint angles ``q`` (N, n_joints)."""
        q = np.atleast_2d(np.asarray(q, float))
        if q.shape[1] != self.n:
            raise InvalidInputError(f"expected joint angles of shape (N, {self.n}), got {q.shape}")
        chain = self._nominal
        if params is not None:
            q = q + params.joint_offset
            if np.any(params.body_offset) or np.any(params.site_offset):
                chain = SerialChain(
                    self.robot,
                    self.site,
                    self.joints,
                    body_offsets=dict(zip(self.bodies, params.body_offset)),
                    site_offset=params.site_offset,
                )
        fk = chain.fk(q)
        T = np.zeros((len(q), 4, 4))
        T[:, :3, :3], T[:, :3, 3], T[:, 3, 3] = fk.R, fk.p, 1.0
        return T


def arm_state(q_body: NDArray, hand: g1.Hand) -> NDArray:
    """x ∈ R¹⁰: waist then the hand's arm, from (…, 29) encoder vectors."""
    q = np.asarray(q_body, float)
    return np.concatenate([q[..., g1.WAIST_SLICE], q[..., g1.ARM_SLICE[hand]]], axis=-1)


def leg_state(q_body: NDArray, leg: g1.Side) -> NDArray:
    """y ∈ R⁶: the leg's six joints."""
    q = np.asarray(q_body, float)
    return q[..., 0:6] if leg is g1.Side.LEFT else q[..., 6:12]


def arm_chain(hand: g1.Hand, robot: RobotModel | None = None) -> CalibratedChain:
    """Pelvis → waist (3) → arm (7) → palm site: the paper's η input x ∈ R¹⁰ (§3.2)."""
    return CalibratedChain(g1.WAIST_JOINTS + g1.ARM_JOINTS[hand], g1.PALM_SITE[hand], robot)


def leg_chain(leg: g1.Side, robot: RobotModel | None = None) -> CalibratedChain:
    """Pelvis → leg (6) → sole site: the paper's leg state y ∈ R⁶ (§3.2)."""
    return CalibratedChain(g1.LEG_JOINTS[leg], g1.FOOT_SITE[leg], robot)
