"""Tests of hero.bench.protocol: the authors' hero_bench_v1 numbers and their validation."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from hero.bench.protocol import HERO_BENCH_V1, LegModel, ReachPrefilter, ReachProtocol
from hero.errors import InvalidInputError


def test_the_paper_layer_of_hero_bench_v1():
    p = HERO_BENCH_V1
    assert p.name == "hero_bench_v1" and p.seed == 20260906
    assert p.table_heights == (0.50, 0.74, 0.88) and p.n_targets == 180
    assert p.candidates_per_height == 100 and p.per_hand == 30
    # windows after the end of the first reach: hold [0, 3 s) open loop; the closed loop runs 3 + 4 s and C3 takes
    # its last second
    assert p.closed_loop_s == 7.0 and p.final_window == (6.0, 7.0)
    assert p.s75 == (0.075, pytest.approx(np.deg2rad(15))) and p.c3[0] == 0.03 and p.s5[0] == 0.05
    assert (p.fall_pelvis_z, p.fall_reference_pelvis_z, p.anchor_xy) == (0.30, 0.50, 0.5)


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(per_hand=51),
        dict(per_hand=0),
        dict(table_heights=()),
        dict(table_heights=(0.5, 0.5)),
        dict(table_heights=(2.0,)),
        dict(x_range=(0.5, 0.3)),
        dict(yaw_deg=(-200.0, 0.0)),
        dict(lhs_dimensions=6),
        dict(lean_pelvis_share=0.0),
        dict(lean_steps=1),
        dict(hold_s=0.0),
        dict(final_window_s=8.0),
        dict(s75=(0.075, 4.0)),
        dict(hand_box=((0.1, -0.1), (0, 0.1), (0, 0.1))),
    ],
)
def test_bad_protocols_are_refused(kwargs):
    with pytest.raises(InvalidInputError):
        replace(HERO_BENCH_V1, **kwargs)


def test_bad_leg_models_and_prefilters_are_refused():
    with pytest.raises(InvalidInputError):
        LegModel(thigh=0.0)
    with pytest.raises(InvalidInputError):
        LegModel(pelvis_x_grid=(0.1, -0.1, 0.01))
    with pytest.raises(InvalidInputError):
        ReachPrefilter(arm_reach=(0.4, 0.1))
    assert ReachProtocol(per_hand=5).n_targets == 30
