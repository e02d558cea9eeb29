"""Oracle estimators: what no robot has on board, as explicitly named upper bounds.

- ``ground_truth`` (:class:`GroundTruthOdometry`): the simulator's true pelvis pose, in the true heading frame of
  the start (the paper's simulation protocol for Table 2: "in simulation, analytical FK and odometry are exact").
- ``mocap`` (paper Table 4, last row): palm and pelvis poses measured by the MOCAP system, read from a
  :class:`hero.sim.mocap.Mocap` (noisy markers on the twin's true links, Kabsch–Umeyama fits), so the reach
  benchmark on the twin can show how close the learned estimators come to the best estimate there is.
Every result that uses one says so.
"""

from __future__ import annotations

import numpy as np

from hero.errors import InvalidInputError
from hero.estimation.odometry import OdometryAnchor
from hero.geometry import compose, inverse
from hero.kinematics.fk import Kinematics
from hero.robot.g1 import Hand
from hero.robot.interface import Proprioception
from hero.sim.mocap import Mocap, MocapConfig
from hero.sim.privileged import PrivilegedState


class GroundTruthOdometry:
    """The simulator's true pelvis pose in the true heading frame at the first reset (``BaseOdometry``)."""

    name = "ground_truth"

    def __init__(self, privileged: PrivilegedState):
        self._truth = privileged
        self._T_heading_world: np.ndarray | None = None

    def reset(self, obs: Proprioception) -> None:
        if self._T_heading_world is None:
            self._T_heading_world = inverse(self._truth.heading_frame())

    def T_heading_pelvis(self, obs: Proprioception) -> np.ndarray:
        if self._T_heading_world is None:
            raise RuntimeError("GroundTruthOdometry.reset() must be called before use")
        return self._T_heading_world @ self._truth.pelvis_pose()


class MocapEndEffector:
    """T_pelvis_palm from the MOCAP fits of the pelvis and the palm (``EndEffectorEstimator``)."""

    name = "mocap"

    def __init__(self, mocap: Mocap):
        self.mocap = mocap
        self._cache: tuple[float, dict[Hand, np.ndarray]] | None = None

    def T_pelvis_palm(self, hand: Hand, obs: Proprioception) -> np.ndarray:
        # one MOCAP frame per control step: both palms come from the same pelvis fit
        if self._cache is None or self._cache[0] != obs.time:
            T_pelvis_room = inverse(self.mocap.link_pose("pelvis").T_room_link)
            self._cache = (
                obs.time,
                {h: T_pelvis_room @ self.mocap.link_pose(f"palm_{h.value}").T_room_link for h in Hand},
            )
        return self._cache[1][hand]


class MocapOdometry:
    """The pelvis motion since reset as MOCAP measures it, in the heading frame of the start (``BaseOdometry``).

    T_heading_pelvis = T_heading_pelvis0 ⊕ (T_room_pelvis ⊖ T_room_pelvis0): like the leg odometries, it is
    anchored at the start pose it is given and reports only the motion since then."""

    name = "mocap"

    def __init__(self, mocap: Mocap, kinematics: Kinematics, T_heading_pelvis0: np.ndarray | None = None):
        self.mocap = mocap
        self._anchor = OdometryAnchor(kinematics, T_heading_pelvis0)
        self._T_heading_pelvis0 = np.eye(4)
        self._T_pelvis0_room: np.ndarray | None = None
        self._cache: tuple[float, np.ndarray] | None = None

    def reset(self, obs: Proprioception, T_heading_pelvis0: np.ndarray | None = None) -> None:
        """Anchor at the start pose (``estimation.odometry.OdometryAnchor``): the heading frame comes from the
        encoders like every odometry's, the motion since then from MOCAP."""
        self._T_heading_pelvis0 = self._anchor.reset(obs, T_heading_pelvis0, self.T_heading_pelvis)
        self._T_pelvis0_room = inverse(self.mocap.link_pose("pelvis").T_room_link)
        self._cache = None

    def T_heading_pelvis(self, obs: Proprioception) -> np.ndarray:
        if self._T_pelvis0_room is None:
            raise RuntimeError("MocapOdometry.reset() must be called before use")
        if self._cache is None or self._cache[0] != obs.time:
            T_pelvis0_pelvis = self._T_pelvis0_room @ self.mocap.link_pose("pelvis").T_room_link
            self._cache = (obs.time, compose(self._T_heading_pelvis0, T_pelvis0_pelvis))
        return self._cache[1]


ORACLES = ("mocap", "ground_truth")


def oracle_end_effector(name: str, plant, mocap_seed: int = 0) -> MocapEndEffector:
    """The palm-estimate oracle ``name`` on a simulated plant."""
    if name != "mocap":
        raise InvalidInputError(f"the only palm-estimate oracle is 'mocap', got {name!r}")
    return MocapEndEffector(Mocap(_simulated(plant, name), MocapConfig(seed=mocap_seed)))


def oracle_odometry(
    name: str, plant, kinematics: Kinematics, T_heading_pelvis0: np.ndarray, mocap_seed: int = 0
) -> MocapOdometry | GroundTruthOdometry:
    """The odometry oracle ``name`` (``mocap``, ``ground_truth``) on a simulated plant."""
    plant = _simulated(plant, name)
    if name == "mocap":
        return MocapOdometry(Mocap(plant, MocapConfig(seed=mocap_seed)), kinematics, T_heading_pelvis0)
    if name == "ground_truth":
        return GroundTruthOdometry(plant.privileged)
    raise InvalidInputError(f"the odometry oracles are {ORACLES}, got {name!r}")


def _simulated(plant, name: str):
    if not hasattr(plant, "privileged"):
        raise InvalidInputError(f"the {name} oracle exists in simulation only")
    return plant
