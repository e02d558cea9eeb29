"""The simulator server's head camera, rendered in a process of its own.

MuJoCo's offscreen renderer holds Python's GIL for the whole frame (a quarter to half a second on the CPU), which
would stall the server's 500 Hz loop; a child process builds the same plant (scene, objects, twin), sets each
state snapshot it is sent, renders colour and depth at the head camera with ``mujoco.Renderer`` and publishes the
frame on ``hero/sim/head_camera``. Depth is clipped as the D435i reports it (``HeadCameraConfig.depth_min/max``).
"""

from __future__ import annotations

import multiprocessing as mp

import numpy as np


class CameraProcess:
    def __init__(self, server_cfg, start_timeout: float = 120.0):
        ctx = mp.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_camera_main, args=(child, server_cfg), name="hero-sim-camera", daemon=True)
        self._proc.start()
        if not self._conn.poll(start_timeout) or self._conn.recv() != "ready":
            raise RuntimeError("the simulator's camera process did not start")
        self._busy = False
        self._seq = 0

    def idle(self) -> bool:
        if self._busy and self._conn.poll():
            self._conn.recv()
            self._busy = False
        return not self._busy

    def request(self, qpos: np.ndarray, qvel: np.ndarray, t: float, wait: bool) -> None:
        """Render and publish the frame of this state (``wait``: return once it is published)."""
        if self._busy:
            self._conn.recv()
        self._seq += 1
        self._conn.send((self._seq, qpos, qvel, t))
        self._busy = True
        if wait:
            self._conn.recv()
            self._busy = False

    def close(self) -> None:
        try:
            self._conn.send(None)
        except (BrokenPipeError, OSError):
            pass
        self._proc.join(timeout=5.0)
        if self._proc.is_alive():
            self._proc.terminate()


def _camera_main(conn, server_cfg) -> None:
    import signal

    import mujoco
    from cyclonedds.pub import DataWriter
    from cyclonedds.topic import Topic

    from hero.deploy.camera import image_to_msg
    from hero.deploy.dds import TOPIC_SIM_CAMERA, participant, qos_latest_frame
    from hero.deploy.messages import RGBDImage_
    from hero.robot.camera import CameraIntrinsics, RGBDImage
    from hero.sim import Plant
    from hero.sim.camera import CAMERA_NAME, HeadCameraConfig
    from hero.sim.rendering import offscreen_renderer

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the server stops this process
    plant = Plant(server_cfg.plant_config())
    model, data = plant.privileged.model, plant.privileged.data
    cam_cfg = HeadCameraConfig()
    sim_intr = cam_cfg.intrinsics
    intr = CameraIntrinsics(width=sim_intr.width, height=sim_intr.height, fy=sim_intr.fy)
    renderer = offscreen_renderer(model, intr.height, intr.width)
    cam = model.camera(CAMERA_NAME).id
    dp = participant(server_cfg.dds)
    writer = DataWriter(dp, Topic(dp, TOPIC_SIM_CAMERA, RGBDImage_), qos=qos_latest_frame())
    conn.send("ready")
    while True:
        job = conn.recv()
        if job is None:
            return
        seq, qpos, qvel, t = job
        data.qpos[:], data.qvel[:] = qpos, qvel
        mujoco.mj_forward(model, data)
        renderer.update_scene(data, camera=cam)
        rgb = renderer.render().copy()
        renderer.enable_depth_rendering()
        renderer.update_scene(data, camera=cam)
        depth = renderer.render().astype(np.float32)
        renderer.disable_depth_rendering()
        depth[(depth < cam_cfg.depth_min) | (depth > cam_cfg.depth_max) | ~np.isfinite(depth)] = 0.0
        writer.write(image_to_msg(RGBDImage(rgb, depth, intr, t), seq))
        conn.send(seq)
