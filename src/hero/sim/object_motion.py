"""A person sliding an object along the table while the robot reaches for it (paper appendix "Moving Object
Grasping"): a smooth, scripted displacement of the object's free joint, applied each control step."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hero.errors import InvalidInputError
from hero.sim.objects import body_name


@dataclass(frozen=True)
class ObjectSlide:
    """Slide object ``name`` by ``displacement`` (x, y in m, world) over ``duration`` s, starting ``start`` s after
    the robot starts moving."""

    name: str
    start: float
    duration: float
    displacement: tuple[float, float]

    def __post_init__(self) -> None:
        if not (0.0 <= self.start <= 60.0 and 0.1 <= self.duration <= 10.0):
            raise InvalidInputError(
                f"a slide starts within [0, 60] s and lasts [0.1, 10] s, got {self.start}, {self.duration}"
            )
        if not all(math.isfinite(v) for v in self.displacement) or math.hypot(*self.displacement) > 0.5:
            raise InvalidInputError(f"a slide moves an object at most 0.5 m, got {self.displacement}")

    def offset(self, t: float) -> np.ndarray:
        """(x, y) displacement at ``t`` s after the start of motion (smoothstep, zero speed at both ends)."""
        s = min(max((t - self.start) / self.duration, 0.0), 1.0)
        return np.asarray(self.displacement, float) * (s * s * (3.0 - 2.0 * s))


class ObjectMover:
    """Moves an object of a plant's scene along an :class:`ObjectSlide`; call :meth:`step` after each control step."""

    def __init__(self, plant, slide: ObjectSlide):
        truth = plant.privileged
        self._model, self._data = truth.model, truth.data
        self.slide = slide
        jnt = self._model.joint(body_name(slide.name) + "_free")
        self._qpos = int(self._model.jnt_qposadr[jnt.id])
        self._dof = int(self._model.jnt_dofadr[jnt.id])
        self._pose0: np.ndarray | None = None
        self._t0: float | None = None

    def start(self) -> None:
        """The robot starts moving now; the slide's clock starts."""
        self._t0 = float(self._data.time)
        self._pose0 = self._data.qpos[self._qpos : self._qpos + 7].copy()

    def step(self) -> None:
        if self._t0 is None:
            return
        t = float(self._data.time) - self._t0
        s = self.slide
        if not s.start <= t <= s.start + s.duration + 0.1:
            return
        # held upright by the person: position along the slide, orientation and height as at the start
        dt = self._model.opt.timestep
        pose = self._pose0.copy()
        pose[:2] += s.offset(t)
        self._data.qpos[self._qpos : self._qpos + 7] = pose
        self._data.qvel[self._dof : self._dof + 6] = 0.0
        self._data.qvel[self._dof : self._dof + 2] = (s.offset(t + dt) - s.offset(t)) / dt
