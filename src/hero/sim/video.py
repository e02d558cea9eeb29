"""Offscreen MP4 recording of a plant from the scene's overview camera, for people to watch (EGL or OSMesa on CPU;
shadows are off in the scene)."""

from __future__ import annotations

from pathlib import Path

from hero.sim.rendering import offscreen_renderer


class VideoRecorder:
    """Call with the plant after each control step; writes every ``every``-th frame to an MP4."""

    def __init__(
        self, plant, path: str | Path, width: int = 640, height: int = 480, every: int = 2, camera: str = "overview"
    ):
        import imageio.v2 as imageio

        self._model, self._data = plant.privileged.model, plant.privileged.data
        self.every = every
        self._count = 0
        self.renderer = offscreen_renderer(self._model, height, width)
        self.camera = camera
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        fps = round(1.0 / (plant.control_dt * every))
        self.writer = imageio.get_writer(str(path), fps=fps, codec="libx264", quality=7, macro_block_size=8)

    def __call__(self, plant) -> None:
        self._count += 1
        if self._count % self.every:
            return
        self.renderer.update_scene(self._data, camera=self.camera)
        self.writer.append_data(self.renderer.render())

    def close(self) -> None:
        self.writer.close()
        self.renderer.close()
