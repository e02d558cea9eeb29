"""Which catalogue object each rendered geom belongs to: the simulator's stand-in for what a vision model
recognises. Used by the simulator-backed detector and segmenter only."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from hero.sim.objects import ObjectSpec, get_object, object_of_body


@dataclass(frozen=True)
class SceneLabels:
    """``geom_object[g]`` is the index into ``objects`` of the object geom g belongs to, −1 for anything
    else (robot, tables, floor)."""

    geom_object: NDArray[np.int64]
    objects: tuple[ObjectSpec, ...]

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> "SceneLabels":
        names: list[str] = []
        geom_object = np.full(model.ngeom, -1, dtype=np.int64)
        for g in range(model.ngeom):
            name = object_of_body(model, int(model.geom_bodyid[g]))
            if name is None:
                continue
            if name not in names:
                names.append(name)
            geom_object[g] = names.index(name)
        return cls(geom_object, tuple(get_object(n) for n in names))

    def object_image(self, segmentation: NDArray) -> NDArray[np.int64]:
        """Per-pixel object index (−1 where no catalogue object is seen)."""
        seg = np.asarray(segmentation)
        out = np.full(seg.shape, -1, dtype=np.int64)
        ok = (seg >= 0) & (seg < len(self.geom_object))
        out[ok] = self.geom_object[seg[ok]]
        return out
