"""A simulated MOCAP system: markers on the palms, the pelvis and a calibration board, seen with noise.

The paper (appendix "MOCAP Setup") puts several markers on each tracked link, measures each marker's offset
from the link origin, and recovers the link's 6-DoF pose from the measured marker positions with the
Kabsch–Umeyama algorithm (< 1.5 mm RMSE), with an Optitrack system of ≤ 0.2 mm accuracy. Here the markers
are rigidly attached to the twin's *true* links (the simulator's state), their positions are reported in
the MOCAP room's own frame with Gaussian noise, and :meth:`Mocap.link_pose` runs
:func:`hero.geometry.kabsch_umeyama` on them. Only relative poses (palm in pelvis, pelvis motion, board in
pelvis) are meaningful to users, as on the real system.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hero.errors import InvalidInputError
from hero.geometry import compose, inverse, kabsch_umeyama, make_pose, matrix_from_rpy
from hero.robot.g1 import Hand

MOCAP_NOISE_STD = 0.0002  # m; paper appendix: Optitrack with ≤ 0.2 mm measurement accuracy
KABSCH_RMSE_LIMIT = 0.0015  # m; paper §3.2 / appendix: link poses from markers within < 1.5 mm RMSE

# Marker offsets in each tracked frame (m), "carefully measured" (paper appendix). Our layout: asymmetric
# so the pose is unambiguous, spread over a few centimetres like markers on the back of a hand.
PALM_MARKERS = np.array(
    [
        [0.000, 0.000, 0.030],
        [0.040, 0.020, 0.028],
        [0.035, -0.025, 0.031],
        [-0.030, 0.015, 0.026],
        [0.010, -0.035, 0.018],
    ]
)
PELVIS_MARKERS = np.array(
    [
        [-0.08, 0.00, 0.05],
        [-0.07, 0.09, 0.02],
        [-0.07, -0.09, 0.03],
        [-0.10, 0.04, -0.04],
        [-0.09, -0.05, -0.05],
        [-0.06, 0.00, 0.10],
    ]
)
BOARD_MARKERS = np.array(
    [  # corners of a 0.2 m board plus one raised off its plane
        [0.0, 0.0, 0.0],
        [0.20, 0.0, 0.0],
        [0.20, 0.15, 0.0],
        [0.0, 0.15, 0.0],
        [0.05, 0.10, 0.02],
    ]
)

MARKER_SETS = {
    "pelvis": PELVIS_MARKERS,
    "palm_left": PALM_MARKERS,
    "palm_right": PALM_MARKERS * [1, -1, 1],
    "board": BOARD_MARKERS,
}


@dataclass(frozen=True)
class MocapConfig:
    noise_std: float = MOCAP_NOISE_STD
    seed: int = 0
    # the MOCAP room's frame in the simulator's world (arbitrary; only relative poses matter)
    room_xyz: tuple[float, float, float] = (1.3, -0.7, 0.02)
    room_rpy: tuple[float, float, float] = (0.0, 0.0, 0.6)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.noise_std) and 0 <= self.noise_std <= 0.01):
            raise InvalidInputError(f"MOCAP noise std must lie in [0, 0.01] m, got {self.noise_std}")


@dataclass(frozen=True)
class MocapPose:
    """A link pose in the MOCAP room frame from its markers, with the Kabsch–Umeyama fit's RMSE (m)."""

    T_room_link: np.ndarray
    rmse: float


class Mocap:
    """Measures marker positions of the plant's true links and recovers link poses by Kabsch–Umeyama."""

    def __init__(self, plant, config: MocapConfig | None = None):
        self.plant = plant
        self.cfg = config or MocapConfig()
        self._rng = np.random.default_rng(self.cfg.seed)
        self._T_room_world = inverse(make_pose(matrix_from_rpy(*self.cfg.room_rpy), self.cfg.room_xyz))

    def _true_link(self, link: str) -> np.ndarray:
        truth = self.plant.privileged
        if link == "pelvis":
            return truth.pelvis_pose()
        if link == "palm_left":
            return truth.palm_pose(Hand.LEFT)
        if link == "palm_right":
            return truth.palm_pose(Hand.RIGHT)
        raise InvalidInputError(f"MOCAP tracks pelvis, palm_left, palm_right (and a board), not {link!r}")

    def markers(self, offsets: np.ndarray, T_world_frame: np.ndarray) -> np.ndarray:
        """Noisy room-frame positions of markers at ``offsets`` in a frame at ``T_world_frame``."""
        T = compose(self._T_room_world, T_world_frame)
        p = offsets @ T[:3, :3].T + T[:3, 3]
        if self.cfg.noise_std:
            p = p + self._rng.normal(0.0, self.cfg.noise_std, p.shape)
        return p

    def fit(self, offsets: np.ndarray, measured: np.ndarray) -> MocapPose:
        T, _, rmse = kabsch_umeyama(offsets, measured)
        return MocapPose(T, rmse)

    def link_pose(self, link: str) -> MocapPose:
        """T_room_link of 'pelvis', 'palm_left' or 'palm_right' from its noisy markers."""
        T_world_link = self._true_link(link)
        offsets = MARKER_SETS[link]
        return self.fit(offsets, self.markers(offsets, T_world_link))

    def board_pose(self, T_world_board: np.ndarray) -> MocapPose:
        """T_room_board of a calibration board held at ``T_world_board`` (markers at BOARD_MARKERS)."""
        return self.fit(BOARD_MARKERS, self.markers(BOARD_MARKERS, T_world_board))

    def palm_in_pelvis(self, hand: Hand) -> tuple[np.ndarray, float]:
        """T_pelvis_palm as MOCAP measures it, and the worse of the two fits' RMSE."""
        pel = self.link_pose("pelvis")
        palm = self.link_pose(f"palm_{hand.value}")
        return inverse(pel.T_room_link) @ palm.T_room_link, max(pel.rmse, palm.rmse)
