"""``--perception oracle``: detection and segmentation from the simulator's truth, an upper bound for perception.

The rendered segmentation gives the candidate objects in view and their exact masks, and each candidate's catalogue
description and name are ranked against the query with the MiniLM sentence embedding. A robot has nothing like it:
results that use it say so. The embedded default perception (``perception.recognition``) works from pixels and depth.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import NDArray

from hero.errors import InvalidInputError, PerceptionError
from hero.perception.detector import Detection, box_mask, check_query
from hero.perception.text import SentenceEmbedder
from hero.robot.camera import RGBDFrame
from hero.sim.objects import ObjectSpec, get_object, object_of_body


@dataclass(frozen=True)
class SceneLabels:
    """``geom_object[g]`` is the index into ``objects`` of the object geom g belongs to, −1 for anything else."""

    geom_object: NDArray[np.int64]
    objects: tuple[ObjectSpec, ...]

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> SceneLabels:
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


@dataclass(frozen=True)
class OracleDetectorConfig:
    # Cosine similarity below which a candidate is not the queried object. all-MiniLM-L6-v2 gives 0.65–0.85 to
    # paraphrases ("the red soda can" / "a red Coca-Cola soda can"), 0.45–0.54 to a different object of the same
    # kind and 0.1–0.3 to unrelated text (ours, not the paper's).
    min_score: float = 0.55
    min_pixels: int = 40  # candidates smaller than this in the image are not detected

    def __post_init__(self) -> None:
        if not -1.0 <= self.min_score <= 1.0:
            raise InvalidInputError(f"min_score must lie in [-1, 1], got {self.min_score}")
        if self.min_pixels < 1:
            raise InvalidInputError(f"min_pixels must be at least 1, got {self.min_pixels}")


@dataclass
class OracleDetector:
    """Candidates from the simulator's segmentation of the camera's last capture, ranked by the similarity of the
    query to each object's description and name (the better of the two)."""

    labels: SceneLabels
    camera: object  # hero.sim.camera.HeadCamera: its segmentation() of the last capture
    cfg: OracleDetectorConfig = field(default_factory=OracleDetectorConfig)
    embedder: SentenceEmbedder = field(default_factory=SentenceEmbedder)

    def candidates(self) -> list[tuple[int, tuple[float, float, float, float], int]]:
        """(object index, box, pixel count) of each catalogue object visible in the last capture."""
        obj = self.labels.object_image(self.camera.segmentation())
        out = []
        for i in np.unique(obj[obj >= 0]):
            rows, cols = np.nonzero(obj == i)
            if len(rows) < self.cfg.min_pixels:
                continue
            box = (float(cols.min()), float(rows.min()), float(cols.max() + 1), float(rows.max() + 1))
            out.append((int(i), box, len(rows)))
        return out

    def scores(self, frame: RGBDFrame, query: str) -> list[tuple[str, float, tuple[float, float, float, float]]]:
        """Every visible candidate's (name, score, box), best first, with no threshold applied."""
        q = check_query(query)
        cands = self.candidates()
        if not cands:
            return []
        specs = [self.labels.objects[i] for i, _, _ in cands]
        texts = [s.description for s in specs] + [s.query for s in specs]
        sim = self.embedder.similarity(q, texts)
        score = np.maximum(sim[: len(specs)], sim[len(specs) :])
        ranked = sorted(zip([s.name for s in specs], score, [b for _, b, _ in cands]), key=lambda t: -t[1])
        return [(n, float(s), b) for n, s, b in ranked]

    def detect(self, frame: RGBDFrame, query: str) -> list[Detection]:
        return [Detection(b, s, n) for n, s, b in self.scores(frame, query) if s >= self.cfg.min_score]

    def warm_up(self) -> None:
        """Load the embedding model and embed every catalogue description once."""
        self.embedder.embed([o.description for o in self.labels.objects] + [o.query for o in self.labels.objects])


@dataclass
class OracleSegmenter:
    """The simulator's segmentation: the catalogue object with the most pixels inside the box, its pixels within
    the box grown by a small margin."""

    labels: SceneLabels
    camera: object
    margin_px: int = 4

    def segment(self, frame: RGBDFrame, box: tuple[float, float, float, float]) -> NDArray[np.bool_]:
        obj = self.labels.object_image(self.camera.segmentation())
        h, w = obj.shape
        inside = box_mask(box, w, h)
        ids, counts = np.unique(obj[inside & (obj >= 0)], return_counts=True)
        if len(ids) == 0:
            raise PerceptionError(f"no object inside the box {tuple(round(v) for v in box)}")
        x0, y0, x1, y1 = box
        m = self.margin_px
        grown = box_mask((x0 - m, y0 - m, x1 + m, y1 + m), w, h)
        return (obj == ids[np.argmax(counts)]) & grown


def oracle_pipeline(plant, **kw):
    """The perception pipeline with the oracle's detector and segmenter on ``plant``'s head camera."""
    from hero.perception.grasp_proposer import AntipodalGraspProposer
    from hero.perception.pipeline import PerceptionPipeline

    labels = SceneLabels.from_model(plant.privileged.model)
    camera = plant.head_camera
    return PerceptionPipeline(
        OracleDetector(labels, camera), OracleSegmenter(labels, camera), AntipodalGraspProposer(), **kw
    )
