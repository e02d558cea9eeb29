"""The robustness benchmark's measurements: hand jitter from the palm trajectory, the palm-mass scene hook."""

from __future__ import annotations

import numpy as np
import pytest

from hero.bench.robustness import PALM_HEAVY_KG, RobustnessConfig, hold_jitter, palm_mass
from hero.errors import InvalidInputError
from hero.sim import Plant, PlantConfig, SceneConfig


def test_jitter_sees_oscillation_not_drift():
    t = np.arange(0.0, 6.0, 0.02)
    drift = np.stack([0.01 * t, -0.02 * t, np.zeros_like(t)], axis=1)
    quiet = hold_jitter(t, drift, 1.0)
    assert quiet["d2_rms_mm"] < 1e-9 and quiet["above_5hz_rms_mm"] < 1e-9
    shake = drift.copy()
    shake[:, 2] += 0.001 * np.sin(2 * np.pi * 8.0 * t)  # 1 mm at 8 Hz
    j = hold_jitter(t, shake, 1.0)
    assert j["above_5hz_rms_mm"] == pytest.approx(1 / np.sqrt(2), rel=0.05)
    assert j["d2_rms_mm"] == pytest.approx(2 * (1 - np.cos(2 * np.pi * 8 * 0.02)) / np.sqrt(2), rel=0.05)
    slow = drift.copy()
    slow[:, 2] += 0.001 * np.sin(2 * np.pi * 1.0 * t)  # 1 mm at 1 Hz: below the band
    assert hold_jitter(t, slow, 1.0)["above_5hz_rms_mm"] < 0.1
    assert np.isnan(hold_jitter(t, drift, 10.0)["d2_rms_mm"])  # no hold window in the log


def test_palm_mass_hook():
    m = Plant(PlantConfig(scene=SceneConfig(builders=(palm_mass(PALM_HEAVY_KG),)))).privileged.model
    for name in ("left_wrist_yaw_link", "right_wrist_yaw_link"):
        assert m.body_mass[m.body(name).id] == pytest.approx(PALM_HEAVY_KG)


def test_config_is_validated():
    with pytest.raises(InvalidInputError, match="cases"):
        RobustnessConfig(cases=("earthquake",))
    with pytest.raises(InvalidInputError, match="controllers"):
        RobustnessConfig(controllers=("mpc",))
