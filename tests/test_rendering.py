"""Offscreen renderers: closing one leaves the others drawing what they see."""

import mujoco
import numpy as np
import pytest

from hero.sim.rendering import offscreen_renderer

_XML = """<mujoco><visual><global offwidth="64" offheight="48"/></visual><worldbody><light pos="0 0 3"/>
<geom type="plane" size="2 2 .1" rgba=".5 .2 .8 1"/><geom type="box" pos="0 0 .2" size=".2 .2 .2" rgba="1 0 0 1"/>
<camera name="c" pos="0 -1.5 1" xyaxes="1 0 0 0 .6 .8"/></worldbody></mujoco>"""


@pytest.fixture
def scene():
    model = mujoco.MjModel.from_xml_string(_XML)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def _draw(renderer, data, segmentation: bool) -> np.ndarray:
    if segmentation:
        renderer.enable_segmentation_rendering()
    renderer.update_scene(data, camera=0)
    image = renderer.render().copy()
    renderer.disable_segmentation_rendering()
    return image


@pytest.mark.parametrize("segmentation", [False, True], ids=["rgb", "segmentation"])
def test_closing_a_renderer_after_another_drew_leaves_the_other_intact(scene, segmentation):
    model, data = scene
    kept = offscreen_renderer(model, 48, 64)
    before = _draw(kept, data, segmentation)
    closed = offscreen_renderer(model, 48, 64)
    _draw(closed, data, segmentation)
    _draw(kept, data, segmentation)  # the kept renderer's context is now the current one
    closed.close()
    np.testing.assert_array_equal(_draw(kept, data, segmentation), before)


def test_a_garbage_collected_renderer_frees_in_its_own_context(scene):
    model, data = scene
    kept = offscreen_renderer(model, 48, 64)
    before = _draw(kept, data, False)
    dropped = offscreen_renderer(model, 48, 64)
    _draw(dropped, data, False)
    _draw(kept, data, False)
    del dropped  # mujoco's __del__ closes it
    np.testing.assert_array_equal(_draw(kept, data, False), before)


def test_close_twice_is_harmless(scene):
    model, _ = scene
    renderer = offscreen_renderer(model, 48, 64)
    renderer.close()
    renderer.close()
