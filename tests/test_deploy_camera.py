"""Cameras for a robot over DDS: recorded frames, the RealSense wrapper's conversions, the RGB-D wire message."""

import numpy as np
import pytest

from hero.deploy.camera import (
    RealSenseCamera,
    RecordedCamera,
    frames_to_image,
    image_to_msg,
    msg_to_image,
    record_frames,
)
from hero.errors import HeroError, InvalidInputError
from hero.robot.camera import CameraIntrinsics, RGBDImage


class _FakeCamera:
    def __init__(self):
        self.intrinsics = CameraIntrinsics(width=32, height=24, fy=30.0, fx_=31.0, cx_=15.0, cy_=11.0)
        self.n = 0

    def capture(self) -> RGBDImage:
        self.n += 1
        rgb = np.full((24, 32, 3), self.n, np.uint8)
        depth = np.full((24, 32), 0.5 + 0.01 * self.n, np.float32)
        return RGBDImage(rgb, depth, self.intrinsics, time=0.1 * self.n)

    def close(self):
        pass


def test_record_and_replay(tmp_path):
    path = record_frames(_FakeCamera(), tmp_path / "rec.npz", frames=3)
    cam = RecordedCamera(path)
    assert len(cam) == 3 and cam.intrinsics == _FakeCamera().intrinsics
    frames = [cam.capture() for _ in range(3)]
    assert [int(f.rgb[0, 0, 0]) for f in frames] == [1, 2, 3]
    assert frames[2].depth[5, 5] == pytest.approx(0.53) and frames[1].time == pytest.approx(0.2)
    with pytest.raises(HeroError, match="replayed"):
        cam.capture()
    looped = RecordedCamera(path, loop=True)
    assert [int(looped.capture().rgb[0, 0, 0]) for _ in range(4)] == [1, 2, 3, 1]


def test_intrinsics_as_a_matrix(tmp_path):
    K = np.array([[600.0, 0, 320], [0, 610.0, 240], [0, 0, 1]])
    np.savez(
        tmp_path / "k.npz",
        rgb=np.zeros((1, 480, 640, 3), np.uint8),
        depth=np.zeros((1, 480, 640), np.float32),
        intrinsics=K,
        time=np.zeros(1),
    )
    cam = RecordedCamera(tmp_path / "k.npz")
    assert (cam.intrinsics.fx, cam.intrinsics.fy, cam.intrinsics.cx, cam.intrinsics.cy) == (600.0, 610.0, 320.0, 240.0)


def test_bad_recordings(tmp_path):
    with pytest.raises(InvalidInputError, match="not found"):
        RecordedCamera(tmp_path / "missing.npz")
    np.savez(tmp_path / "a.npz", rgb=np.zeros((2, 4, 4, 3), np.uint8))
    with pytest.raises(InvalidInputError, match="not an RGB-D recording"):
        RecordedCamera(tmp_path / "a.npz")
    np.savez(
        tmp_path / "b.npz",
        rgb=np.zeros((2, 16, 16, 3), np.uint8),
        depth=np.zeros((3, 16, 16), np.float32),
        intrinsics=np.ones(4) * 20,
        time=np.zeros(2),
    )
    with pytest.raises(InvalidInputError, match="N ≥ 1 frames"):
        RecordedCamera(tmp_path / "b.npz")


def test_wire_message_round_trip():
    img = _FakeCamera().capture()
    msg = image_to_msg(img, seq=4)
    back = msg_to_image(type(msg).deserialize(msg.serialize()))
    assert np.array_equal(back.rgb, img.rgb) and np.array_equal(back.depth, img.depth)
    assert back.intrinsics == img.intrinsics and back.time == img.time
    msg.depth = msg.depth[:-4]
    with pytest.raises(InvalidInputError, match="depth bytes"):
        msg_to_image(msg)


def test_realsense_conversion():
    intr = CameraIntrinsics()
    z16 = np.full((480, 640), 1234, np.uint16)
    z16[0, 0] = 0
    img = frames_to_image(np.zeros((480, 640, 3), np.uint8), z16, 0.001, intr, 5.0)
    assert img.depth.dtype == np.float32 and img.depth[1, 1] == pytest.approx(1.234) and img.depth[0, 0] == 0


def test_realsense_without_pyrealsense2(monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_rs(name, *a, **k):
        if name == "pyrealsense2":
            raise ImportError("No module named 'pyrealsense2'")
        return real_import(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_rs)
    with pytest.raises(HeroError, match=r"hero\[realsense\]"):
        RealSenseCamera()


@pytest.mark.slow
def test_perceive_a_recorded_frame_as_the_rendered_one(tmp_path):
    """`hero perceive --camera-file`: a recording of the head camera gives the palm target the live camera gives."""
    import json

    from hero.cli.main import main
    from hero.sim import Plant, PlantConfig
    from hero.sim.grasp_scenes import make_setup

    plant = Plant(PlantConfig(scene=make_setup("standard", seed=0).scene_config()))
    record_frames(plant.head_camera, tmp_path / "frames.npz", 1)
    plant.close()
    assert (
        main(["perceive", "coke can", "--camera-file", str(tmp_path / "frames.npz"), "--out", str(tmp_path / "rec")])
        == 0
    )
    assert main(["perceive", "coke can", "--out", str(tmp_path / "live")]) == 0
    rec = json.loads((tmp_path / "rec" / "perception.json").read_text())
    live = json.loads((tmp_path / "live" / "perception.json").read_text())
    assert rec["object"] == "coke_can" and rec["assumed_pose"].startswith("default")
    assert np.allclose(rec["T_base_palm"], live["T_base_palm"], atol=0.005)
    assert main(["perceive", "coke can", "--camera-file", str(tmp_path / "frames.npz"), "--frame", "3"]) == 2
