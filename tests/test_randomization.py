"""Domain randomisation: drawn values stay in their ranges and reach the compiled plant through the scene hook."""

from __future__ import annotations

import numpy as np
import pytest

from hero.errors import InvalidInputError
from hero.robot import g1
from hero.robot.model import build_robot_spec
from hero.sim import Plant, PlantConfig, SceneConfig
from hero.sim.randomization import RandomizationConfig, palm_bodies, robot_bodies, sample_randomization


@pytest.fixture(scope="module")
def spec_info():
    spec = build_robot_spec()
    return robot_bodies(spec), {n: float(spec.body(n).mass) for n in palm_bodies()}


def test_draws_stay_in_range(spec_info):
    bodies, palms = spec_info
    cfg = RandomizationConfig()
    assert len(bodies) == 44 and bodies[0] == g1.PELVIS_BODY
    rng = np.random.default_rng(0)
    draws = [sample_randomization(cfg, rng, bodies, palms) for _ in range(200)]
    for r in draws:
        for name, m in r.palm_mass:
            assert 0.5 * palms[name] <= m <= 3.0 * palms[name] + 1.5
        assert 0.25 <= r.friction <= 1.25 and 0 <= r.control_delay_steps <= 2
        offsets = dict(r.com_offsets)
        assert np.all(np.abs(offsets["pelvis"]) <= [0.025, 0.05, 0.05])
        assert np.all(np.abs(offsets["torso_link"]) <= 0.01)
        if r.push is not None:
            assert 20 <= np.hypot(*r.push.force[:2]) <= 80 and r.push.force[2] == 0
    assert {r.control_delay_steps for r in draws} == {0, 1, 2}
    assert 0.35 < np.mean([r.push is not None for r in draws]) < 0.65
    heavy = max(m for r in draws for _, m in r.palm_mass)
    assert heavy > 2.0  # the range reaches palms several times their nominal 0.46 kg


def test_hook_reaches_the_compiled_plant(spec_info):
    bodies, palms = spec_info
    r = sample_randomization(RandomizationConfig(), np.random.default_rng(3), bodies, palms)
    nominal = Plant(PlantConfig()).privileged.model
    plant = Plant(PlantConfig(scene=SceneConfig(builders=(r,)), control_delay_steps=r.control_delay_steps, push=r.push))
    m = plant.privileged.model
    for name, mass in r.palm_mass:
        b = m.body(name).id
        assert m.body_mass[b] == pytest.approx(mass)
        ratio = mass / nominal.body_mass[b]
        np.testing.assert_allclose(m.body_inertia[b], nominal.body_inertia[b] * ratio, rtol=1e-6)
    d = dict(r.com_offsets)["torso_link"]
    b = m.body("torso_link").id
    # the offset is along the body's inertial frame axes as given: the CoM moved by its length
    assert np.linalg.norm(m.body_ipos[b] - nominal.body_ipos[b]) == pytest.approx(np.linalg.norm(d), abs=1e-9)
    for geom in ("floor", "left_foot_box", "right_foot_box"):
        assert m.geom_friction[m.geom(geom).id][0] == pytest.approx(r.friction)


def test_nominal_config_leaves_the_robot_as_it_is(spec_info):
    bodies, palms = spec_info
    r = sample_randomization(RandomizationConfig.nominal(), np.random.default_rng(0), bodies, palms)
    assert r.push is None and r.control_delay_steps == 0
    a, b = Plant(PlantConfig()).privileged.model, Plant(PlantConfig(scene=SceneConfig(builders=(r,)))).privileged.model
    np.testing.assert_allclose(a.body_mass, b.body_mass)
    np.testing.assert_allclose(a.body_ipos, b.body_ipos)


@pytest.mark.parametrize(
    "bad",
    [
        dict(friction=(1.0, 0.5)),
        dict(control_delay_steps=(0, 3)),
        dict(push_probability=1.5),
        dict(ee_added_mass=(-1.0, 1.0)),
        dict(base_com_offset=(0.2, 0.0, 0.0)),
    ],
)
def test_bad_ranges_are_refused(bad):
    with pytest.raises(InvalidInputError):
        RandomizationConfig(**bad)
