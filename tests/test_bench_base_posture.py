"""Tests of hero.bench.base_posture: the authors' flat-foot leg prior, geometric reach check and lean ramp."""

from __future__ import annotations

import numpy as np
import pytest

from hero.bench.base_posture import bench_base, leg_prior, reach_prefilter
from hero.bench.protocol import HERO_BENCH_V1
from hero.errors import InvalidInputError
from hero.robot.g1 import Hand

LEGS = HERO_BENCH_V1.legs


def _chain(pelvis_pitch: float, hip: float, knee: float, ankle: float) -> tuple[float, float]:
    """Sole centre relative to the pelvis (x forward, z up) of the sagittal chain, summed link by link."""
    angles = np.cumsum([pelvis_pitch, hip, knee, ankle])
    lengths = [LEGS.hip_drop, LEGS.thigh, LEGS.shank, LEGS.ankle_to_sole]
    return (
        float(-sum(L * np.sin(a) for L, a in zip(lengths, angles))),
        float(-sum(L * np.cos(a) for L, a in zip(lengths, angles))),
    )


@pytest.mark.parametrize("height,pitch", [(0.7567, 0.0), (0.66, 0.20), (0.62, 0.38), (0.74, 0.10)])
def test_leg_prior_puts_the_pelvis_at_the_height_over_a_flat_sole(height, pitch):
    p = leg_prior(height, pitch)
    assert p.feasible
    assert pitch + p.hip_pitch + p.knee + p.ankle_pitch == pytest.approx(0.0, abs=1e-12)  # the sole is flat
    x, z = _chain(pitch, p.hip_pitch, p.knee, p.ankle_pitch)
    assert -z == pytest.approx(height, abs=1e-9)
    assert -x == pytest.approx(p.pelvis_x, abs=1e-9)  # the pelvis that far ahead of the ankle
    lo, hi = LEGS.ankle_pitch_range
    assert lo + LEGS.joint_margin <= p.ankle_pitch <= hi - LEGS.joint_margin
    assert p.knee - abs(p.hip_pitch) + pitch <= LEGS.flat_foot_closure_max + 1e-9
    # the prior takes the grid offset nearest the preferred −2 cm that satisfies the rules
    assert abs(p.pelvis_x - LEGS.pelvis_x_preferred) <= 0.15


def test_leg_prior_near_standing_is_the_default_pose():
    p = leg_prior(HERO_BENCH_V1.standing_root_z, 0.0)
    # the G1's default pose (hip −0.312, knee 0.669, ankle −0.363) stands at 0.7567 m; the prior's knee is close
    assert p.knee == pytest.approx(0.669, abs=0.1) and p.hip_pitch == pytest.approx(-0.312, abs=0.1)


def test_leg_prior_refuses_a_pelvis_too_low_for_a_flat_foot():
    assert not leg_prior(0.12, 0.0).feasible
    assert not leg_prior(0.95, 0.0).feasible  # beyond the straight leg


def test_prefilter_checks_reach_torso_and_legs():
    h = HERO_BENCH_V1.standing_root_z
    legs = leg_prior(h, 0.0)
    shoulder = np.array([0.0, -0.1002, h + 0.2918])  # upright: the right shoulder straight above its offset
    assert reach_prefilter(shoulder + [0.30, -0.05, -0.10], Hand.RIGHT, h, 0.0, 0.0, legs)
    assert not reach_prefilter(shoulder + [0.40, 0.0, 0.0], Hand.RIGHT, h, 0.0, 0.0, legs)  # beyond 0.38 m
    assert not reach_prefilter(shoulder + [0.05, 0.0, 0.05], Hand.RIGHT, h, 0.0, 0.0, legs)  # within 0.12 m
    assert not reach_prefilter(np.array([0.15, -0.05, h + 0.1]), Hand.RIGHT, h, 0.0, 0.0, legs)  # in the torso
    knee = np.array([0.0, -LEGS.hip_lateral, h - LEGS.hip_drop]) + np.array(
        [-LEGS.thigh * np.sin(legs.hip_pitch), 0.0, -LEGS.thigh * np.cos(legs.hip_pitch)]
    )
    assert not reach_prefilter(knee + [0.10, 0.0, 0.0], Hand.RIGHT, h, 0.0, 0.0, legs)  # on the thigh


def test_lean_ramp_keeps_the_first_lean_that_passes():
    upright = bench_base(0.74, 0.02, np.array([0.30, -0.22, 0.95]), Hand.RIGHT)
    assert upright.lean == 0.0 and upright.reach_prefilter_ok
    assert upright.pelvis_height == pytest.approx(HERO_BENCH_V1.standing_root_z - 0.02)
    low = bench_base(0.50, 0.10, np.array([0.35, -0.25, 0.62]), Hand.RIGHT)
    steps = np.deg2rad(55.0) * np.arange(8) / 7  # the squat ramp
    k = int(np.argmin(np.abs(steps - low.lean)))
    assert low.lean == pytest.approx(steps[k]) and k > 0 and low.reach_prefilter_ok
    assert low.pelvis_pitch == pytest.approx(0.4 * low.lean)
    assert low.waist_pitch == pytest.approx(min(0.6 * low.lean, 0.52))
    # every earlier lean of the ramp fails the check
    for lean in steps[:k]:
        legs = leg_prior(low.pelvis_height, 0.4 * lean)
        assert not reach_prefilter(
            np.array([0.35, -0.25, 0.62]), Hand.RIGHT, low.pelvis_height, 0.4 * lean, min(0.6 * lean, 0.52), legs
        )


def test_unreachable_target_keeps_the_largest_lean_and_says_so():
    far = bench_base(0.74, 0.0, np.array([0.9, -0.2, 0.9]), Hand.RIGHT)
    assert not far.reach_prefilter_ok and far.lean == pytest.approx(np.deg2rad(45.0))
    with pytest.raises(InvalidInputError):
        bench_base(0.50, 0.60, np.array([0.4, -0.2, 0.6]), Hand.RIGHT)  # no flat-foot base at 0.16 m
