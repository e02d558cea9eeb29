"""Box-prompted segmentation: a detection box → the object's pixel mask (paper appendix: the box prompts
SAM-3).

- :class:`SamSegmenter`: SAM through ``transformers``, from weights in a local directory; the mask with the
  best predicted IoU wins. (SAM-3, the paper's segmenter, is in ``transformers`` too, but its image
  processor needs torchvision, which this CPU-only install leaves out; see docs/decisions.md.)
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from hero.errors import InvalidInputError, PerceptionError
from hero.perception.detector import _local_model_dir
from hero.robot.camera import RGBDFrame


@runtime_checkable
class Segmenter(Protocol):
    """``segment`` returns an H×W boolean mask of the object in the box; it raises PerceptionError when
    the box holds no object."""

    def segment(self, frame: RGBDFrame, box: tuple[float, float, float, float]) -> NDArray[np.bool_]: ...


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
        inputs = self.processor(images=Image.fromarray(frame.rgb), input_boxes=[[[x0, y0, x1, y1]]],
                                return_tensors="pt").to(self.device)
        with torch.inference_mode():
            out = self.model(**inputs, multimask_output=True)
        # undo SAM's resize and padding: needs the resized (unpadded) input size
        masks = self.processor.post_process_masks(out.pred_masks.cpu(), inputs["original_sizes"].cpu(),
                                                  inputs["reshaped_input_sizes"].cpu())[0]
        masks = masks.reshape(-1, *masks.shape[-2:]).numpy().astype(bool)  # candidates × H × W
        iou = out.iou_scores.cpu().numpy().reshape(-1)
        if masks.shape[0] != iou.shape[0] or masks.shape[1:] != frame.depth.shape:
            raise PerceptionError(f"unexpected SAM output: masks {masks.shape}, scores {iou.shape}")
        best = masks[int(np.argmax(iou))]
        if not best.any():
            raise PerceptionError(f"the segmenter found nothing inside the box {tuple(round(v) for v in box)}")
        return best
