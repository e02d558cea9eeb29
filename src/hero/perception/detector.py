"""Open-vocabulary detection: a free-form query and a colour image → boxes with scores (paper §4,
appendix "Object of Interest from Language").

Detectors here: :class:`GroundingDinoDetector` (the paper's detector) and :class:`Owlv2Detector`, through Hugging
Face ``transformers``, from weights in a local directory. The embedded detector that needs no downloaded weights is
in ``perception.recognition``; the simulator-backed upper bound in ``perception.oracle``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from hero.errors import InvalidInputError, ModelNotFoundError
from hero.robot.camera import RGBDFrame

MAX_QUERY_CHARS = 200


def check_query(query: str) -> str:
    """The query stripped; an empty, overlong or non-text query is refused."""
    if not isinstance(query, str):
        raise InvalidInputError(f"the query must be text, got {type(query).__name__}")
    q = " ".join(query.split())
    if not q or not any(c.isalpha() for c in q):
        raise InvalidInputError('the query must name an object in words, e.g. "red apple"')
    if len(q) > MAX_QUERY_CHARS:
        raise InvalidInputError(f"the query must be at most {MAX_QUERY_CHARS} characters, got {len(q)}")
    return q


@dataclass(frozen=True, eq=False)
class Detection:
    """A box (x0, y0, x1, y1) in pixels, half-open on the right/bottom, its score, the label the detector gave it,
    and the object's pixel mask when the detector segments as well (H×W bool, else None)."""

    box: tuple[float, float, float, float]
    score: float
    label: str
    mask: NDArray[np.bool_] | None = None

    def __post_init__(self) -> None:
        x0, y0, x1, y1 = self.box
        if not (np.all(np.isfinite(self.box)) and x1 > x0 and y1 > y0):
            raise InvalidInputError(f"a detection box needs x1 > x0 and y1 > y0, got {self.box}")

    def clipped(self, width: int, height: int) -> Detection:
        x0, y0, x1, y1 = self.box
        box = (max(0.0, x0), max(0.0, y0), min(float(width), x1), min(float(height), y1))
        return Detection(box, self.score, self.label, self.mask)


@runtime_checkable
class Detector(Protocol):
    """``detect`` returns detections for the query, best first, all above the detector's threshold; an
    empty list means no object in view matches."""

    def detect(self, frame: RGBDFrame, query: str) -> list[Detection]: ...


def _local_model_dir(path: str | Path, what: str) -> Path:
    p = Path(path).expanduser()
    if not (p.is_dir() and (p / "config.json").is_file()):
        raise ModelNotFoundError(
            f"{what} weights not found: {p} must be a local directory with config.json and the weights "
            "(save_pretrained output); nothing is downloaded"
        )
    return p


def _to_detections(boxes, scores, labels, width: int, height: int) -> list[Detection]:
    out = []
    for box, score, label in zip(boxes, scores, labels):
        b = [float(v) for v in box]
        b = [
            min(max(b[0], 0.0), width),
            min(max(b[1], 0.0), height),
            min(max(b[2], 0.0), width),
            min(max(b[3], 0.0), height),
        ]
        if b[2] - b[0] < 1.0 or b[3] - b[1] < 1.0:
            continue  # degenerate after clipping to the image
        out.append(Detection((b[0], b[1], b[2], b[3]), float(score), str(label)))
    return sorted(out, key=lambda d: -d.score)


@dataclass
class GroundingDinoDetector:
    """Grounding DINO through ``transformers`` (paper §4), loaded from ``model_dir`` only.

    Thresholds follow the Grounding DINO release's demo defaults (box 0.35, text 0.25).
    """

    model_dir: str | Path
    box_threshold: float = 0.35
    text_threshold: float = 0.25
    device: str = "cpu"

    def __post_init__(self) -> None:
        for name in ("box_threshold", "text_threshold"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise InvalidInputError(f"{name} must lie in [0, 1], got {v}")
        d = _local_model_dir(self.model_dir, "Grounding DINO")
        from transformers import AutoModelForZeroShotObjectDetection, AutoProcessor

        self.processor = AutoProcessor.from_pretrained(d, local_files_only=True)
        self.model = (
            AutoModelForZeroShotObjectDetection.from_pretrained(d, local_files_only=True).to(self.device).eval()
        )

    def detect(self, frame: RGBDFrame, query: str) -> list[Detection]:
        import torch
        from PIL import Image

        q = check_query(query).lower().rstrip(".") + "."  # Grounding DINO expects lower case, '.'-terminated
        h, w = frame.rgb.shape[:2]
        inputs = self.processor(images=Image.fromarray(frame.rgb), text=q, return_tensors="pt").to(self.device)
        with torch.inference_mode():
            outputs = self.model(**inputs)
        with warnings.catch_warnings():  # transformers warns that the `labels` key will change meaning
            warnings.simplefilter("ignore", FutureWarning)
            res = self.processor.post_process_grounded_object_detection(
                outputs,
                inputs["input_ids"],
                threshold=self.box_threshold,
                text_threshold=self.text_threshold,
                target_sizes=[(h, w)],
            )[0]
        labels = res["text_labels"] if "text_labels" in res else res["labels"]
        return _to_detections(res["boxes"].cpu().numpy(), res["scores"].cpu().numpy(), labels, w, h)


@dataclass
class Owlv2Detector:
    """OWLv2 through ``transformers``, loaded from ``model_dir`` only; one text query per call."""

    model_dir: str | Path
    threshold: float = 0.2
    device: str = "cpu"

    def __post_init__(self) -> None:
        if not 0.0 <= self.threshold <= 1.0:
            raise InvalidInputError(f"threshold must lie in [0, 1], got {self.threshold}")
        d = _local_model_dir(self.model_dir, "OWLv2")
        from transformers import Owlv2ForObjectDetection, Owlv2Processor

        self.processor = Owlv2Processor.from_pretrained(d, local_files_only=True)
        self.model = Owlv2ForObjectDetection.from_pretrained(d, local_files_only=True).to(self.device).eval()

    def detect(self, frame: RGBDFrame, query: str) -> list[Detection]:
        import torch
        from PIL import Image

        q = check_query(query)
        h, w = frame.rgb.shape[:2]
        inputs = self.processor(text=[[q]], images=Image.fromarray(frame.rgb), return_tensors="pt").to(self.device)
        with torch.inference_mode():
            outputs = self.model(**inputs)
        # OWLv2 pads the image to a square before resizing: boxes are relative to the padded square
        side = max(h, w)
        res = self.processor.post_process_grounded_object_detection(
            outputs,
            threshold=self.threshold,
            target_sizes=[(side, side)],
            text_labels=[[q]],
        )[0]
        labels = res.get("text_labels") or [q] * len(res["scores"])
        return _to_detections(res["boxes"].cpu().numpy(), res["scores"].cpu().numpy(), labels, w, h)


def box_mask(box: tuple[float, float, float, float], width: int, height: int) -> NDArray[np.bool_]:
    """Boolean image that is True inside the box."""
    x0, y0, x1, y1 = (int(round(v)) for v in box)
    m = np.zeros((height, width), bool)
    m[max(0, y0) : max(0, y1), max(0, x0) : max(0, x1)] = True
    return m
