"""Head cameras for a robot over DDS: the RealSense D435i, frames served by the simulator server, recorded files.

Each gives what the simulated camera gives (:class:`hero.robot.camera.Camera`): an :class:`RGBDImage` at
640 × 480 — colour, metric depth aligned to colour (0 = no return), pinhole intrinsics, the capture time.

* :class:`RealSenseCamera`: pyrealsense2 (the optional extra ``realsense``), colour rgb8 and depth z16 at 30 Hz,
  depth aligned to colour with ``rs.align``, intrinsics of the colour stream.
* :class:`DdsCamera`: the simulator server's rendered frames on ``hero/sim/head_camera`` (``RGBDImage_``).
* :class:`RecordedCamera`: replays an ``.npz`` of frames (rgb (N,H,W,3) uint8, depth (N,H,W) float32 m,
  intrinsics (4,) fx fy cx cy or (3,3) K, time (N,)); :func:`record_frames` writes one from any camera.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np

from hero.errors import HeroError, InvalidInputError, RobotConnectionError
from hero.robot.camera import CameraIntrinsics, RGBDImage

WIDTH, HEIGHT, FPS = 640, 480, 30  # D435i colour stream the project uses (robot.camera.CameraIntrinsics)


# ---------------------------------------------------------------------------------------------- wire format
def image_to_msg(image: RGBDImage, seq: int):
    from hero.deploy.messages import RGBDImage_

    intr = image.intrinsics
    return RGBDImage_(
        seq=seq,
        stamp=float(image.time),
        width=intr.width,
        height=intr.height,
        fx=intr.fx,
        fy=intr.fy,
        cx=intr.cx,
        cy=intr.cy,
        rgb=np.ascontiguousarray(image.rgb, np.uint8).tobytes(),
        depth=np.ascontiguousarray(image.depth, "<f4").tobytes(),
    )


def msg_to_image(msg) -> RGBDImage:
    w, h = int(msg.width), int(msg.height)
    if len(msg.rgb) != w * h * 3 or len(msg.depth) != w * h * 4:
        raise InvalidInputError(
            f"an RGB-D message of {w}×{h} needs {w * h * 3} colour and {w * h * 4} depth bytes, "
            f"got {len(msg.rgb)} and {len(msg.depth)}"
        )
    intr = CameraIntrinsics(
        width=w, height=h, fy=float(msg.fy), fx_=float(msg.fx), cx_=float(msg.cx), cy_=float(msg.cy)
    )
    rgb = np.frombuffer(bytes(msg.rgb), np.uint8).reshape(h, w, 3)
    depth = np.frombuffer(bytes(msg.depth), "<f4").reshape(h, w).astype(np.float32)
    return RGBDImage(rgb, depth, intr, float(msg.stamp))


# ---------------------------------------------------------------------------------------------- served frames
class DdsCamera:
    """The latest frame the simulator server published (its renderer at the head camera)."""

    def __init__(self, dds, timeout: float = 30.0):
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic

        from hero.deploy.dds import TOPIC_SIM_CAMERA, participant, qos_latest_frame
        from hero.deploy.messages import RGBDImage_

        dp = participant(dds)
        self._reader = DataReader(dp, Topic(dp, TOPIC_SIM_CAMERA, RGBDImage_), qos=qos_latest_frame())
        self.timeout = timeout
        self._latest: RGBDImage | None = None
        self.intrinsics = CameraIntrinsics()

    def capture(self, newer_than: float | None = None) -> RGBDImage:
        """The latest frame; waits for one (taken at robot time > ``newer_than`` when given)."""
        end = time.monotonic() + self.timeout
        while True:
            for msg in self._reader.take(N=4):
                if hasattr(msg, "rgb"):
                    self._latest = msg_to_image(msg)
                    self.intrinsics = self._latest.intrinsics
            if self._latest is not None and (newer_than is None or self._latest.time > newer_than):
                return self._latest
            if time.monotonic() > end:
                raise RobotConnectionError(
                    f"no head-camera frame from the simulator server within "
                    f"{self.timeout:.0f} s (is it running with --camera-hz > 0?)"
                )
            time.sleep(0.01)

    def close(self) -> None:
        self._reader = None


# ---------------------------------------------------------------------------------------------- recorded frames
class RecordedCamera:
    """Replays recorded frames in order; ``loop`` starts over at the end, otherwise the end is an error."""

    def __init__(self, path: str | Path, loop: bool = False):
        p = Path(path)
        if not p.is_file():
            raise InvalidInputError(f"camera recording not found: {p}")
        try:
            with np.load(p) as z:
                rgb, depth = z["rgb"], z["depth"]
                intr = np.asarray(z["intrinsics"], float)
                stamps = np.asarray(z["time"], float) if "time" in z else np.arange(len(rgb)) / FPS
        except (KeyError, ValueError, OSError) as exc:
            raise InvalidInputError(
                f"{p} is not an RGB-D recording (needs rgb, depth, intrinsics, time): {exc}"
            ) from None
        if rgb.ndim != 4 or rgb.shape[-1] != 3 or rgb.dtype != np.uint8:
            raise InvalidInputError(f"{p}: rgb must be (N, H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
        n, h, w = rgb.shape[:3]
        if n == 0 or depth.shape != (n, h, w) or stamps.shape != (n,):
            raise InvalidInputError(
                f"{p}: need N ≥ 1 frames with depth (N, H, W) and time (N,); got rgb {rgb.shape}, "
                f"depth {depth.shape}, time {stamps.shape}"
            )
        if intr.shape == (3, 3):
            intr = np.array([intr[0, 0], intr[1, 1], intr[0, 2], intr[1, 2]])
        if intr.shape != (4,):
            raise InvalidInputError(f"{p}: intrinsics must be fx fy cx cy (4,) or K (3, 3), got {intr.shape}")
        self.intrinsics = CameraIntrinsics(
            width=w, height=h, fy=float(intr[1]), fx_=float(intr[0]), cx_=float(intr[2]), cy_=float(intr[3])
        )
        self._rgb, self._depth, self._time = rgb, depth.astype(np.float32), stamps
        self.loop = loop
        self.index = 0

    def __len__(self) -> int:
        return len(self._rgb)

    def capture(self) -> RGBDImage:
        if self.index >= len(self):
            if not self.loop:
                raise HeroError(f"the recording's {len(self)} frames have all been replayed")
            self.index = 0
        i = self.index
        self.index += 1
        return RGBDImage(self._rgb[i], self._depth[i], self.intrinsics, float(self._time[i]))

    def close(self) -> None:
        pass


def record_frames(camera, path: str | Path, frames: int, interval: float = 0.0) -> Path:
    """Capture ``frames`` images from ``camera`` and save them as a recording :class:`RecordedCamera` replays."""
    if not 1 <= frames <= 10_000:
        raise InvalidInputError(f"frames must lie in [1, 10000], got {frames}")
    images = []
    for _ in range(frames):
        images.append(camera.capture())
        if interval > 0:
            time.sleep(interval)
    i0 = images[0].intrinsics
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(
        p,
        rgb=np.stack([im.rgb for im in images]),
        depth=np.stack([im.depth for im in images]),
        intrinsics=np.array([i0.fx, i0.fy, i0.cx, i0.cy]),
        time=np.array([im.time for im in images]),
    )
    return p


# ---------------------------------------------------------------------------------------------- RealSense
class RealSenseCamera:
    """An Intel RealSense (the G1's D435i) through pyrealsense2; frames on the host's monotonic clock."""

    def __init__(
        self, serial: str | None = None, width: int = WIDTH, height: int = HEIGHT, fps: int = FPS, timeout: float = 5.0
    ):
        rs = _pyrealsense2()
        self._rs = rs
        self._pipe = rs.pipeline()
        config = rs.config()
        if serial:
            config.enable_device(serial)
        config.enable_stream(rs.stream.color, width, height, rs.format.rgb8, fps)
        config.enable_stream(rs.stream.depth, width, height, rs.format.z16, fps)
        try:
            profile = self._pipe.start(config)
        except RuntimeError as exc:
            raise RobotConnectionError(
                f"cannot start the RealSense camera ({exc}); is it plugged in (`rs-enumerate-devices`)?"
            ) from exc
        self.depth_scale = float(profile.get_device().first_depth_sensor().get_depth_scale())
        self._align = rs.align(rs.stream.color)
        ci = profile.get_stream(rs.stream.color).as_video_stream_profile().get_intrinsics()
        self.intrinsics = CameraIntrinsics(
            width=ci.width, height=ci.height, fy=float(ci.fy), fx_=float(ci.fx), cx_=float(ci.ppx), cy_=float(ci.ppy)
        )
        self.timeout_ms = int(timeout * 1000)
        self._lock = threading.Lock()

    def capture(self) -> RGBDImage:
        with self._lock:
            frames = self._pipe.wait_for_frames(self.timeout_ms)
            aligned = self._align.process(frames)
            color, depth = aligned.get_color_frame(), aligned.get_depth_frame()
            if not color or not depth:
                raise RobotConnectionError("the RealSense delivered a frame set without colour or depth")
            return frames_to_image(
                np.asanyarray(color.get_data()),
                np.asanyarray(depth.get_data()),
                self.depth_scale,
                self.intrinsics,
                time.monotonic(),
            )

    def close(self) -> None:
        try:
            self._pipe.stop()
        except RuntimeError:
            pass


def frames_to_image(
    color: np.ndarray, depth_z16: np.ndarray, depth_scale: float, intrinsics: CameraIntrinsics, stamp: float
) -> RGBDImage:
    """An RGBDImage from the driver's arrays: rgb8 colour and z16 depth already aligned to it (metres = z16 × scale)."""
    depth = depth_z16.astype(np.float32) * np.float32(depth_scale)
    return RGBDImage(np.ascontiguousarray(color, dtype=np.uint8), depth, intrinsics, stamp)


def _pyrealsense2():
    try:
        import pyrealsense2 as rs
    except ImportError:
        raise HeroError(
            "the RealSense camera needs pyrealsense2: pip install 'hero[realsense]' "
            "(or Intel's librealsense Python bindings)"
        ) from None
    return rs
