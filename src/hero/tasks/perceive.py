"""Perception as a task sets it up: which chain runs (``--perception``) and the frame it is given.

``embedded`` (the default) needs nothing but the package: objects from pixels and depth, recognised by the shipped
image model and matched to the query in words (``perception.recognition``). ``grounding-dino`` / ``owlv2`` (+ ``sam``)
run open-vocabulary models from local weight folders. ``oracle`` reads the simulator's segmentation and object
identities — an upper bound, and every result that uses it says so.
"""

from __future__ import annotations

from dataclasses import dataclass

from hero.errors import InvalidInputError
from hero.estimation.camera import CameraExtrinsicBelief
from hero.perception.pipeline import PerceptionPipeline
from hero.robot.camera import RGBDFrame

PERCEPTIONS = ("embedded", "oracle", "grounding-dino", "owlv2")
SEGMENTERS = ("default", "sam")


@dataclass(frozen=True)
class PerceptionChoice:
    perception: str = "embedded"
    detector_model: str | None = None  # local weights folder of Grounding DINO / OWLv2 (save_pretrained output)
    segmenter: str = "default"  # "default": the chain's own masks; "sam": SAM from segmenter_model
    segmenter_model: str | None = None

    def __post_init__(self) -> None:
        if self.perception not in PERCEPTIONS:
            raise InvalidInputError(f"perception must be one of {PERCEPTIONS}, got {self.perception!r}")
        if self.segmenter not in SEGMENTERS:
            raise InvalidInputError(f"segmenter must be one of {SEGMENTERS}, got {self.segmenter!r}")
        if self.perception in ("grounding-dino", "owlv2") and not self.detector_model:
            raise InvalidInputError(
                f"--perception {self.perception} needs --detector-model DIR (a local "
                "save_pretrained folder; nothing is downloaded)"
            )
        if self.segmenter == "sam" and not self.segmenter_model:
            raise InvalidInputError("--segmenter sam needs --segmenter-model DIR (a local save_pretrained folder)")

    @property
    def label(self) -> str:
        """What ran, for summaries: 'embedded', 'oracle', 'grounding-dino + sam', …"""
        return self.perception + (" + sam" if self.segmenter == "sam" else "")


def make_pipeline(choice: PerceptionChoice, plant=None) -> PerceptionPipeline:
    """The chain ``choice`` names; the oracle needs the simulated ``plant``."""
    if choice.perception == "oracle":
        if plant is None or not hasattr(plant, "privileged"):
            raise InvalidInputError("--perception oracle exists in simulation only")
        from hero.perception.oracle import oracle_pipeline

        pipe = oracle_pipeline(plant)
    elif choice.perception == "embedded":
        from hero.perception.recognition import embedded_pipeline

        pipe = embedded_pipeline()
    else:
        from hero.perception.detector import GroundingDinoDetector, Owlv2Detector
        from hero.perception.grasp_proposer import AntipodalGraspProposer
        from hero.perception.segmenter import BoxSegmenter

        det = (
            GroundingDinoDetector(choice.detector_model)
            if choice.perception == "grounding-dino"
            else Owlv2Detector(choice.detector_model)
        )
        pipe = PerceptionPipeline(det, BoxSegmenter(), AntipodalGraspProposer())
    if choice.segmenter == "sam":
        from hero.perception.segmenter import SamSegmenter

        pipe.segmenter = SamSegmenter(choice.segmenter_model)
    return pipe


def capture_frame(robot, belief: CameraExtrinsicBelief) -> RGBDFrame:
    """An image from the robot's head camera with the robot's belief of where the camera was."""
    image = robot.head_camera.capture()
    return belief.frame(image, robot.read())
