"""Retargeting a parallel-jaw grasp to the Dex-3 hand (paper §4 and appendix "Grasp Retargeting").

The grasp frame (x approach, y closing axis, z = x × y) is first taken as the palm frame (palm x = the
fingers' direction, z = the axis the finger joints turn about, y = the palm normal side); then:
1. rotate 45° about z so the thumb opposes the two fingers along the jaw's closing axis — the Dex-3's
   thumb-to-finger line runs diagonally in the palm's x–y plane (−45° for the right hand, whose palm
   faces +y, +45° for the left);
2. of the two equivalent jaw orientations (closing axis ±y), keep the one nearer the hand's neutral pose;
3. clip the palm yaw to ±70° (the convention of the authors' ``data_tools/reach_specs.py``,
   R = Rz(yaw)·Ry(−pitch)·Rx(roll) on the neutral palm);
4. place the palm so the grasp point sits at the hand's grasp centre (``grasp_centre_in_palm``);
5. a pre-grasp pose backed off along the approach, needed when the straight path from the hand's current
   position would come at the object from another direction than the grasp's approach.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hero.errors import InvalidInputError
from hero.geometry import make_pose, matrix_from_rpy, rotation_angle, rpy_from_matrix
from hero.perception.grasp_proposer import Grasp
from hero.robot.g1 import Hand


def _rz(theta: float) -> NDArray[np.float64]:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class RetargetConfig:
    thumb_rotation_deg: float = 45.0  # paper §4: "rotate the AnyGrasp pose by 45° around the z-axis"
    yaw_limit_deg: float = 70.0  # paper §4 / appendix: yaw clipped within 70° (also data_tools/reach_specs.py)
    # Where the grasped object's centre sits in the right palm frame when the Dex-3 closes on it: between
    # the thumb pad and the two finger pads, in front of the palm face (+y); mirrored for the left hand.
    # (0.09, 0.05) is the pads' midpoint at half closure (tests/test_retarget.py). Ours, measured on the
    # grasp bench: with the grasp scenes' contact model (sim.objects.GRASP_IMPRATIO) a palm that brushes the
    # object on the way in sticks to it, so the palm stays 5 cm from the object's centre (0.04: 92 of 111
    # wbc trials, 0.05: 99, 0.055: 98); 1 cm nearer the thumb base than the pads' midpoint, the fingers wrap it.
    grasp_centre_right: tuple[float, float, float] = (0.08, 0.05, 0.0)
    pregrasp_distance: float = 0.10  # m backed off along the approach
    # path-vs-approach angle above which the pre-grasp is required. Ours: 0, the pre-grasp is always visited,
    # so the last 10 cm come along the approach (30°: 82 of 111 wbc bench trials, 0°: 86)
    pregrasp_angle_deg: float = 0.0
    # the finger closure (robot.g1.hand_pose) the hand closes towards; the closing stops at contact and
    # squeezes a fixed amount past it (control.fingers), so the full preset is only reached on a miss
    closure: float = 1.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.yaw_limit_deg <= 180.0:
            raise InvalidInputError(f"yaw_limit_deg must lie in [0, 180], got {self.yaw_limit_deg}")
        if not -90.0 <= self.thumb_rotation_deg <= 90.0:
            raise InvalidInputError(f"thumb_rotation_deg must lie in [-90, 90], got {self.thumb_rotation_deg}")
        if not 0.0 <= self.pregrasp_distance <= 0.5:
            raise InvalidInputError(f"pregrasp_distance must lie in [0, 0.5] m, got {self.pregrasp_distance}")
        if not 0.0 <= self.closure <= 1.0:
            raise InvalidInputError(f"closure must lie in [0, 1], got {self.closure}")

    def grasp_centre(self, hand: Hand) -> NDArray[np.float64]:
        x, y, z = self.grasp_centre_right
        return np.array([x, y if hand is Hand.RIGHT else -y, z])


@dataclass(frozen=True, eq=False)
class Dex3Grasp:
    """What the execution stage needs: the hand, the palm target and pre-grasp (base frame), whether the
    pre-grasp must be visited first, and the finger closure preset."""

    hand: Hand
    T_base_palm: NDArray[np.float64]
    T_base_pregrasp: NDArray[np.float64]
    pregrasp_required: bool
    closure: float
    grasp: Grasp
    yaw_deg: float  # palm yaw after clipping
    yaw_clipped: bool

    @property
    def grasp_point(self) -> NDArray[np.float64]:
        return self.grasp.position


def palm_yaw(R_base_palm: NDArray) -> float:
    """Yaw (rad) of a palm orientation in the convention of the authors' ``data_tools/reach_specs.py`` (neutral
    palm = identity)."""
    return float(rpy_from_matrix(R_base_palm)[2])


def retarget_to_dex3(
    grasp: Grasp, hand: Hand, palm_position_base: NDArray | None = None, cfg: RetargetConfig | None = None
) -> Dex3Grasp:
    """The Dex-3 palm target for a parallel-jaw grasp; ``palm_position_base`` is where the palm is now
    (for the pre-grasp decision; None = always visit the pre-grasp)."""
    cfg = cfg or RetargetConfig()
    hand = Hand(hand)
    theta = math.radians(cfg.thumb_rotation_deg) * (-1.0 if hand is Hand.RIGHT else 1.0)
    R_g = grasp.T_base_grasp[:3, :3]
    flip = np.diag([1.0, -1.0, -1.0])  # the same jaw with its closing axis reversed
    options = [R_g @ _rz(theta), R_g @ flip @ _rz(theta)]
    R = min(options, key=lambda Rp: float(rotation_angle(Rp)))  # nearer the neutral palm (identity)

    roll, pitch_m, yaw = rpy_from_matrix(R)
    limit = math.radians(cfg.yaw_limit_deg)
    clipped = bool(abs(yaw) > limit)
    if clipped:
        yaw = math.copysign(limit, yaw)
        R = matrix_from_rpy(roll, pitch_m, yaw)
    p = grasp.position - R @ cfg.grasp_centre(hand)
    T_palm = make_pose(R, p)

    approach = grasp.approach
    T_pre = make_pose(R, p - cfg.pregrasp_distance * approach)
    if palm_position_base is None:
        required = True
    else:
        path = p - np.asarray(palm_position_base, float)
        n = np.linalg.norm(path)
        required = bool(
            n > 1e-6 and math.degrees(math.acos(np.clip(path @ approach / n, -1, 1))) > cfg.pregrasp_angle_deg
        )
    return Dex3Grasp(hand, T_palm, T_pre, bool(required), cfg.closure, grasp, float(math.degrees(yaw)), clipped)
