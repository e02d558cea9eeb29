"""SE(3) algebra, rotation representations, pose errors and Kabsch–Umeyama alignment."""

from hero.geometry.kabsch import kabsch_umeyama
from hero.geometry.rotations import (
    floor_pose,
    matrix_from_quat,
    matrix_from_rot6d,
    matrix_from_rotvec,
    matrix_from_rpy,
    quat_from_matrix,
    remove_yaw,
    rot6d_from_matrix,
    rotation_angle,
    rotvec_from_matrix,
    rpy_from_matrix,
    yaw_of,
    yaw_rotation,
)
from hero.geometry.se3 import (
    compose,
    inverse,
    inverse_compose,
    make_pose,
    pose_error,
    rotation_of,
    translation_of,
)

__all__ = [
    "compose",
    "floor_pose",
    "inverse",
    "inverse_compose",
    "kabsch_umeyama",
    "make_pose",
    "matrix_from_quat",
    "matrix_from_rot6d",
    "matrix_from_rotvec",
    "matrix_from_rpy",
    "pose_error",
    "quat_from_matrix",
    "remove_yaw",
    "rot6d_from_matrix",
    "rotation_angle",
    "rotation_of",
    "rotvec_from_matrix",
    "rpy_from_matrix",
    "translation_of",
    "yaw_of",
    "yaw_rotation",
]
