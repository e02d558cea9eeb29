"""The simulator server's head camera: the frame served over DDS is the frame the in-process camera renders."""

from __future__ import annotations

import numpy as np
import pytest

from _dds_server import SimServer
from hero.deploy.dds import DdsConfig

pytestmark = pytest.mark.slow


def test_served_frame_equals_the_in_process_render(tmp_path):
    from hero.deploy.camera import DdsCamera
    from hero.sim import Plant, PlantConfig, SceneConfig, TableConfig
    from hero.sim.camera import HeadCameraMount

    srv = SimServer(["--lockstep", "--camera-hz", "5"], tmp_path / "server.log")
    try:
        cam = DdsCamera(DdsConfig(domain=srv.domain, interface="lo"), timeout=120.0)
        served = cam.capture()  # the frame of the reset state (transient-local: it was sent before we joined)
    finally:
        srv.stop()
    plant = Plant(
        PlantConfig(scene=SceneConfig(tables=(TableConfig(height=0.74, edge_x=0.30),), builders=(HeadCameraMount(),)))
    )
    with plant:
        local = plant.head_camera.capture()
    assert served.rgb.shape == (480, 640, 3) and served.time == 0.0
    intr = served.intrinsics
    assert (intr.fx, intr.fy, intr.cx, intr.cy) == (
        local.intrinsics.fx,
        local.intrinsics.fy,
        local.intrinsics.cx,
        local.intrinsics.cy,
    )
    assert np.mean(np.abs(served.rgb.astype(int) - local.rgb.astype(int))) < 1.0
    valid = (served.depth > 0) & (local.depth > 0)
    assert valid.mean() > 0.5  # the floor and the table fill most of the view
    assert np.allclose(served.depth[valid], local.depth[valid], atol=1e-4)
