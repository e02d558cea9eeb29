"""Simulated MOCAP: marker noise and Kabsch–Umeyama pose recovery within the paper's 1.5 mm RMSE."""

import numpy as np
import pytest

from hero.errors import InvalidInputError
from hero.geometry import inverse, make_pose, matrix_from_rpy, pose_error
from hero.robot.g1 import Hand
from hero.sim import Plant
from hero.sim.mocap import KABSCH_RMSE_LIMIT, MARKER_SETS, Mocap, MocapConfig


@pytest.fixture(scope="module")
def plant():
    return Plant()


def test_noise_free_mocap_recovers_relative_poses_exactly(plant):
    m = Mocap(plant, MocapConfig(noise_std=0.0))
    T, rmse = m.palm_in_pelvis(Hand.LEFT)
    T_true = inverse(plant.privileged.pelvis_pose()) @ plant.privileged.palm_pose(Hand.LEFT)
    te, re = pose_error(T, T_true)
    assert te < 1e-9 and re < 1e-9 and rmse < 1e-9


def test_noisy_markers_give_submillimetre_poses(plant):
    m = Mocap(plant, MocapConfig(seed=3))
    errs = []
    for _ in range(50):
        T, rmse = m.palm_in_pelvis(Hand.RIGHT)
        assert rmse < KABSCH_RMSE_LIMIT
        errs.append(pose_error(T, inverse(plant.privileged.pelvis_pose()) @ plant.privileged.palm_pose(Hand.RIGHT)))
    errs = np.array(errs)
    assert errs[:, 0].mean() < 0.001 and np.rad2deg(errs[:, 1].mean()) < 1.0
    assert errs[:, 0].mean() > 0  # the noise is really there


def test_board_pose_and_room_frame(plant):
    m = Mocap(plant, MocapConfig(noise_std=0.0))
    T_world_board = make_pose(matrix_from_rpy(0.3, -0.2, 1.0), [0.6, 0.1, 1.2])
    T_room_board = m.board_pose(T_world_board).T_room_link
    T_room_pelvis = m.link_pose("pelvis").T_room_link
    np.testing.assert_allclose(
        inverse(T_room_pelvis) @ T_room_board, inverse(plant.privileged.pelvis_pose()) @ T_world_board, atol=1e-9
    )
    assert not np.allclose(T_room_board, T_world_board)  # the room frame is not the world
    assert MARKER_SETS["palm_right"][:, 1].tolist() == (-MARKER_SETS["palm_left"][:, 1]).tolist()


def test_bad_config_and_link_are_refused(plant):
    with pytest.raises(InvalidInputError):
        MocapConfig(noise_std=-1.0)
    with pytest.raises(InvalidInputError, match="tracks"):
        Mocap(plant).link_pose("head")
