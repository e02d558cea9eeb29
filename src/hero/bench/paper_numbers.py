"""The paper's published reach-tracking numbers, in one place, for side-by-side tables.

Each row maps a metric to (mean, std) in the paper's units (cm, deg, rad), or None where the paper prints "–".
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

PaperRow = Mapping[str, "tuple[float, float] | None"]


def _row(trans: tuple[float, float], rot: tuple[float, float], joint: tuple[float, float] | None) -> PaperRow:
    return MappingProxyType({"translation_cm": trans, "rotation_deg": rot, "joint_rad": joint})


# Paper Table 2 ("Simulation tracking comparison", MuJoCo, averaged over the three table heights).
PAPER_TABLE2_SIM: Mapping[str, PaperRow] = MappingProxyType(
    {
        "HERO": _row((2.48, 1.15), (11.23, 3.97), (0.17, 0.03)),
        "SONIC": _row((4.10, 2.12), (16.65, 9.27), None),
        "AMO": _row((8.29, 3.82), (13.85, 5.91), (0.02, 0.00)),
        "FALCON": _row((13.57, 4.41), (19.33, 5.30), (0.02, 0.00)),
    }
)

# Paper Table 3 ("Real-world tracking comparison", MoCap on hardware).
PAPER_TABLE3_REAL: Mapping[str, PaperRow] = MappingProxyType(
    {
        "PD Controller": _row((12.09, 3.14), (40.82, 36.27), (0.24, 0.03)),
        "SONIC": _row((13.38, 1.43), (16.75, 10.06), None),
        "HERO (full)": _row((2.44, 0.86), (8.22, 3.52), (0.21, 0.05)),
    }
)

# Paper Table 4 ("Forward-model ablation", real-world MoCap): EE pose estimate / base pose estimate, where
# "FK" is analytical FK (leg odometry for the base) and "Ours" the learned η / ξ; the last row is the oracle.
PAPER_TABLE4_FORWARD_MODEL: Mapping[str, PaperRow] = MappingProxyType(
    {
        "FK / FK": _row((4.67, 1.30), (14.59, 3.99), (0.20, 0.03)),
        "Ours / FK": _row((3.35, 0.70), (14.07, 3.93), (0.19, 0.03)),
        "FK / Ours": _row((3.89, 1.06), (14.28, 4.75), (0.20, 0.04)),
        "Ours / Ours": _row((2.56, 1.23), (12.06, 4.38), (0.18, 0.03)),
        "MoCap / MoCap": _row((2.44, 0.86), (8.22, 3.52), (0.21, 0.05)),
    }
)
# The project's target for the nominal robot on the authors' reach protocol (full loop, every estimator set):
# mean translation and rotation error of the closed loop's final window.
NOMINAL_REACH_MAX_CM = 1.0
NOMINAL_REACH_MAX_DEG = 5.0
# The targets for the reach benchmark on the twin (learned estimators, full loop): mean translation error
# within the paper's real-robot result (Table 3/4: 2.44 cm) and within 10 % of the MOCAP oracle.
TWIN_REACH_MAX_CM = 2.44
TWIN_REACH_ORACLE_MARGIN = 0.10

# Paper Table 5 ("Closed-loop feedback ablation", real-world MoCap).
PAPER_TABLE5_ABLATION: Mapping[str, PaperRow] = MappingProxyType(
    {
        "HERO (full)": _row((2.44, 0.86), (8.22, 3.52), (0.21, 0.05)),
        "w/o Replan": _row((5.17, 2.21), (16.13, 4.66), (0.21, 0.03)),
        "w/o Goal Adj.": _row((2.71, 0.87), (9.38, 2.72), (0.20, 0.03)),
    }
)

# Paper appendix "Whole-Body Reaching Workspace Analysis", Table 7 ("Reachable workspace volume"), m³:
# single arm and both arms (union), arms-only (14 DoFs) and arms + waist (17 DoFs).
PAPER_TABLE7_WORKSPACE_M3: Mapping[str, Mapping[str, float]] = MappingProxyType(
    {
        "arms_only": MappingProxyType({"single": 0.166, "both": 0.248}),
        "arms_waist": MappingProxyType({"single": 0.426, "both": 0.523}),
    }
)

# Paper Table 6 ("FK and odometry accuracy", real G1, MOCAP ground truth): mean errors of the end-effector
# pose (cm, deg) and of the base odometry (cm, deg) per method. The twin's targets are the "Learned FK" row.
PAPER_TABLE6_FK: Mapping[str, Mapping[str, float]] = MappingProxyType(
    {
        "analytical": MappingProxyType({"ee_cm": 1.30, "ee_deg": 6.03, "odom_cm": 1.00, "odom_deg": 0.49}),
        "calibrated": MappingProxyType({"ee_cm": 0.58, "ee_deg": 2.83, "odom_cm": 0.51, "odom_deg": 0.51}),
        "learned_direct": MappingProxyType({"ee_cm": 4.44, "ee_deg": 7.06, "odom_cm": 0.53, "odom_deg": 0.75}),
        "learned_residual": MappingProxyType({"ee_cm": 0.50, "ee_deg": 3.18, "odom_cm": 0.52, "odom_deg": 0.46}),
    }
)
# The learned models must also beat analytical FK by this fraction on each metric.
FK_MIN_IMPROVEMENT = 0.40
# Paper §3.2: inference of η and ξ within 0.2 ms per call.
FK_INFERENCE_BUDGET_MS = 0.2

# Paper Table 1 ("Open-vocabulary grasping success", real G1): successes out of 3 trials per object on the
# general (0.74 m) and short (0.56 m) tables, per method; objects in the table's row order.
PAPER_TABLE1_GRASP: Mapping[str, Mapping[str, tuple[int, int]]] = MappingProxyType(
    {
        "coke_can": MappingProxyType({"PD Controller": (2, 0), "SONIC": (0, 2), "HERO": (3, 3)}),
        "estop_button": MappingProxyType({"PD Controller": (0, 0), "SONIC": (2, 0), "HERO": (3, 3)}),
        "piranha_plant": MappingProxyType({"PD Controller": (0, 0), "SONIC": (0, 0), "HERO": (3, 3)}),
        "orange_cube": MappingProxyType({"PD Controller": (0, 0), "SONIC": (0, 0), "HERO": (3, 3)}),
        "olive_oil_bottle": MappingProxyType({"PD Controller": (0, 1), "SONIC": (0, 0), "HERO": (2, 2)}),
        "game_cartridge": MappingProxyType({"PD Controller": (1, 0), "SONIC": (0, 0), "HERO": (2, 3)}),
        "chip_can": MappingProxyType({"PD Controller": (1, 1), "SONIC": (0, 0), "HERO": (2, 3)}),
        "hand_soap": MappingProxyType({"PD Controller": (0, 0), "SONIC": (2, 3), "HERO": (3, 3)}),
        "robot_hand": MappingProxyType({"PD Controller": (0, 0), "SONIC": (0, 0), "HERO": (3, 2)}),
        "red_apple": MappingProxyType({"PD Controller": (0, 0), "SONIC": (0, 1), "HERO": (3, 2)}),
    }
)
# Paper Fig. 5: HERO in the ten testing scenes (3 trials each) and the five cluttered layouts (3 each);
# appendix "Language Sensitivity": both apples picked as asked (qualitative, counted here as 2/2); appendix
# "Moving Object Grasping": two trials shown, both grasped.
PAPER_GRASP_SCENES = (22, 30)
PAPER_GRASP_CLUTTER = (12, 15)
PAPER_GRASP_LANGUAGE = (2, 2)
PAPER_GRASP_MOVING = (2, 2)
# The project's targets (success fractions) for the nominal robot with what a real G1 has (embedded perception,
# analytical FK and leg odometry), on report seeds: beyond the paper's real-robot 90 % / 73.3 % / 80 %.
GRASP_TARGETS: Mapping[str, float] = MappingProxyType(
    {"objects": 0.95, "scenes": 0.85, "clutter": 0.85, "language": 1.0, "moving": 0.80, "absent": 1.0}
)  # every absent object refused (ours)
# ... and on the digital twin with the learned η / ξ and the calibrated camera (paper: 90 %, 73.3 %, 80 %).
TWIN_GRASP_TARGETS: Mapping[str, float] = MappingProxyType({"objects": 0.90, "scenes": 0.80, "clutter": 0.80})
# Perception from an image to a grasp within 0.5 s median per query on a laptop CPU.
PERCEPTION_BUDGET_S = 0.5
