"""The reference-clip library: targets in the paper's box, clips from the standing pose to the IK goal, palm
references consistent with FK, and a loader that rejects malformed files."""

from __future__ import annotations

import numpy as np
import pytest

from hero.errors import InvalidInputError, ModelNotFoundError
from hero.kinematics.fk import Kinematics
from hero.robot import g1
from hero.robot.g1 import Hand
from hero.train.reference_library import HANDS, LibraryConfig, build_library, load_library, sample_target, save_library


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    path = tmp_path_factory.mktemp("lib") / "refs.npz"
    save_library(build_library(LibraryConfig(clips=3, seed=2)), path, "test")
    return load_library(path)


def test_targets_lie_in_the_sampling_box_on_their_hands_side():
    cfg = LibraryConfig()
    rng = np.random.default_rng(0)
    for _ in range(200):
        hand, T = sample_target(cfg, rng)
        x, y, z = T[:3, 3]
        assert 0.1 <= x <= 0.5 and 0.65 <= z <= 1.15 and -0.5 <= y <= 0.5
        assert (y >= -cfg.max_cross_midline) if hand is Hand.LEFT else (y <= cfg.max_cross_midline)


def test_clips_start_standing_and_palm_references_match_fk(library):
    kin = Kinematics()
    assert library.num_clips == 3 and library.dt == pytest.approx(0.02)
    for c in range(library.num_clips):
        s, n = int(library.clip_start[c]), int(library.clip_length[c])
        q = library.q_body[s : s + n].astype(float)
        np.testing.assert_allclose(q[0], g1.default_body_pose(), atol=1e-5)
        for k in (0, n // 2, n - 1):
            for i, h in enumerate(HANDS):
                T = kin.T_pelvis_palm(h, q[k])
                np.testing.assert_allclose(library.palm_pos[s + k, i], T[:3, 3], atol=1e-5)
                q_walk = q[k].copy()
                q_walk[g1.WAIST_SLICE] = 0.0
                np.testing.assert_allclose(
                    library.palm_pos_walk[s + k, i], kin.T_pelvis_palm(h, q_walk)[:3, 3], atol=1e-5
                )
        assert np.abs(np.linalg.norm(library.palm_quat[s : s + n], axis=-1) - 1).max() < 1e-5
        assert 0.45 < library.base_height[s : s + n].min() and library.base_height[s : s + n].max() < 0.8


def test_loader_rejects_missing_and_foreign_files(tmp_path):
    with pytest.raises(ModelNotFoundError, match="hero train references"):
        load_library(tmp_path / "none.npz")
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    with pytest.raises(InvalidInputError, match="hero-reference-library-v1"):
        load_library(tmp_path / "other.npz")


def test_config_rejects_bad_values():
    with pytest.raises(InvalidInputError, match="clips"):
        LibraryConfig(clips=0)
    with pytest.raises(InvalidInputError, match="x_range"):
        LibraryConfig(x_range=(0.5, 0.1))
