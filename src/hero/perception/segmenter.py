"""Box-prompted segmentation: a detection box → the object's pixel mask (paper appendix: the box prompts
SAM-3).

- :class:`BoxSegmenter`: no model, from depth: the class-agnostic proposal (``perception.proposals``) that best
  fills the box — the default beside Grounding DINO / OWLv2.
- :class:`SamSegmenter`: SAM through ``transformers``, from weights in a local directory; the mask with the
  best predicted IoU wins. (SAM-3, the paper's segmenter, is in ``transformers`` too, but its image
  processor needs torchvision, which this CPU-only install leaves out; see docs/decisions.md.)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from hero.errors import InvalidInputError, PerceptionError
from hero.perception.detector import _local_model_dir, box_mask
from hero.perception.proposals import Proposal, ProposalConfig, propose_objects
from hero.perception.table import TableEstimate, TableFitConfig, fit_table
from hero.robot.camera import RGBDFrame


@runtime_checkable
class Segmenter(Protocol):
    """``segment`` returns an H×W boolean mask of the object in the box; it raises PerceptionError when
    the box holds no object."""

    def segment(self, frame: RGBDFrame, box: tuple[float, float, float, float]) -> NDArray[np.bool_]: ...


@dataclass
class BoxSegmenter:
    """The proposal from depth that best fills the box: the most pixels inside it, as a share of the box and of the
    proposal (their product), kept within the box grown by ``margin_px``. Proposals are kept for the last frame."""

    proposals: ProposalConfig = field(default_factory=ProposalConfig)
    table_fit: TableFitConfig = field(default_factory=TableFitConfig)
    margin_px: int = 6
    min_fill: float = 0.05  # below this product the box holds no proposal
    uses_table = True

    def __post_init__(self) -> None:
        if self.margin_px < 0 or not 0.0 < self.min_fill <= 1.0:
            raise InvalidInputError(
                f"margin_px must be ≥ 0 and min_fill in (0, 1], got {self.margin_px}, {self.min_fill}"
            )
        self._last: tuple[object, list[Proposal]] | None = None

    def segment(
        self, frame: RGBDFrame, box: tuple[float, float, float, float], table: TableEstimate | None = None
    ) -> NDArray[np.bool_]:
        x0, y0, x1, y1 = (float(v) for v in box)
        if not (x1 > x0 and y1 > y0):
            raise InvalidInputError(f"the box needs x1 > x0 and y1 > y0, got {box}")
        if self._last is not None and self._last[0] is frame.depth:
            props = self._last[1]
        else:
            props = propose_objects(
                frame, table if table is not None else fit_table(frame, self.table_fit), self.proposals
            )
            self._last = (frame.depth, props)
        h, w = frame.depth.shape
        inside = box_mask(box, w, h)
        area = max(1, int(inside.sum()))
        best, best_fill = None, self.min_fill
        for p in props:
            k = int((p.mask & inside).sum())
            fill = (k / area) * (k / p.pixels)
            if fill > best_fill:
                best, best_fill = p, fill
        if best is None:
            raise PerceptionError(f"no object from depth fills the box {tuple(round(v) for v in box)}")
        m = self.margin_px
        return best.mask & box_mask((x0 - m, y0 - m, x1 + m, y1 + m), w, h)


@dataclass
class SamSegmenter:
    """SAM with a box prompt, from ``model_dir`` only."""

    model_dir: str | Path
    device: str = "cpu"

    def __post_init__(self) -> None:
        d = _local_model_dir(self.model_dir, "SAM")
        from transformers import SamModel, SamProcessor

        self.processor = SamProcessor.from_pretrained(d, local_files_only=True)
        self.model = SamModel.from_pretrained(d, local_files_only=True).to(self.device).eval()

    def segment(self, frame: RGBDFrame, box: tuple[float, float, float, float]) -> NDArray[np.bool_]:
        import torch
        from PIL import Image

        x0, y0, x1, y1 = (float(v) for v in box)
        if not (x1 > x0 and y1 > y0):
            raise InvalidInputError(f"the box needs x1 > x0 and y1 > y0, got {box}")
        inputs = self.processor(
            images=Image.fromarray(frame.rgb), input_boxes=[[[x0, y0, x1, y1]]], return_tensors="pt"
        ).to(self.device)
        with torch.inference_mode():
            out = self.model(**inputs, multimask_output=True)
        # undo SAM's resize and padding: needs the resized (unpadded) input size
        masks = self.processor.post_process_masks(
            out.pred_masks.cpu(), inputs["original_sizes"].cpu(), inputs["reshaped_input_sizes"].cpu()
        )[0]
        masks = masks.reshape(-1, *masks.shape[-2:]).numpy().astype(bool)  # candidates × H × W
        iou = out.iou_scores.cpu().numpy().reshape(-1)
        if masks.shape[0] != iou.shape[0] or masks.shape[1:] != frame.depth.shape:
            raise PerceptionError(f"unexpected SAM output: masks {masks.shape}, scores {iou.shape}")
        best = masks[int(np.argmax(iou))]
        if not best.any():
            raise PerceptionError(f"the segmenter found nothing inside the box {tuple(round(v) for v in box)}")
        return best
