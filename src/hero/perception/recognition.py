"""``--perception embedded``: objects from pixels and depth, recognised by a small image model trained here, matched
to the query in words.

Each class-agnostic proposal (``perception.proposals``) is cropped from the colour image with its mask and given,
with its size on the table from depth, to :class:`Recognizer` — a convolutional network of ~0.12 M parameters shipped
in the package (``models/recognizer.pt``, trained by ``hero train recognizer`` on rendered scenes; docs/perception.md)
that gives a probability for each catalogue object and for "other". The query is compared in words with the
catalogue's *descriptions* only (:class:`DescriptionMatcher`; never their query strings) and with a list of things
that are not in the catalogue; the proposal most likely to be what the query names is detected, and nothing is when
no proposal is plausibly it (an empty list: the pipeline's NoMatchError).

The recogniser knows the catalogue's objects and nothing else: novel objects need the open-vocabulary detectors
(Grounding DINO / OWLv2 + SAM) with their weights.
"""

from __future__ import annotations

import json
import pickle
import re
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from hero.errors import HeroError, InvalidInputError, ModelNotFoundError
from hero.perception.detector import Detection, check_query
from hero.perception.proposals import Proposal, ProposalConfig, propose_objects
from hero.perception.table import TableEstimate, TableFitConfig, fit_table
from hero.perception.text import SentenceEmbedder
from hero.robot.camera import RGBDFrame
from hero.sim.objects import OBJECTS

OTHER = "other"
CLASSES: tuple[str, ...] = tuple(o.name for o in OBJECTS) + (OTHER,)
CROP_SIZE = 64  # px, the side of the square crop the network sees
CROP_MARGIN = 0.15  # the crop's side is the proposal box's longer side enlarged by this share
# Geometric inputs from depth, and the scale each is divided by: the top's and the lowest visible point's height
# above the table, the footprint's long and short extent (m), the median distance (m), whether the outline is hidden.
FEATURES = ("height", "base", "extent_long", "extent_short", "distance", "occluded")
FEATURE_SCALE = (0.25, 0.25, 0.25, 0.25, 1.0, 1.0)
WEIGHTS_FILE = "recognizer.pt"

# Things that are not in the catalogue, against which a query is also compared: a query nearer one of them than any
# description names something else (ours: the 80 COCO class names without those that name a catalogue object's
# kind — apple, orange, broccoli, carrot, book, bottle, cup, dog).
NOT_IN_CATALOGUE: tuple[str, ...] = (
    "a person",
    "a bicycle",
    "a car",
    "a motorcycle",
    "an airplane",
    "a bus",
    "a train",
    "a truck",
    "a boat",
    "a traffic light",
    "a fire hydrant",
    "a stop sign",
    "a parking meter",
    "a bench",
    "a bird",
    "a cat",
    "a horse",
    "a sheep",
    "a cow",
    "an elephant",
    "a bear",
    "a zebra",
    "a giraffe",
    "a backpack",
    "an umbrella",
    "a handbag",
    "a tie",
    "a suitcase",
    "a frisbee",
    "skis",
    "a snowboard",
    "a sports ball",
    "a kite",
    "a baseball bat",
    "a baseball glove",
    "a skateboard",
    "a surfboard",
    "a tennis racket",
    "a wine glass",
    "a fork",
    "a knife",
    "a spoon",
    "a bowl",
    "a banana",
    "a sandwich",
    "a hot dog",
    "a pizza",
    "a donut",
    "a cake",
    "a chair",
    "a couch",
    "a potted plant",
    "a bed",
    "a dining table",
    "a toilet",
    "a tv",
    "a laptop",
    "a mouse",
    "a remote",
    "a keyboard",
    "a cell phone",
    "a microwave",
    "an oven",
    "a toaster",
    "a sink",
    "a refrigerator",
    "a clock",
    "a vase",
    "scissors",
    "a teddy bear",
    "a hair drier",
    "a toothbrush",
)


# ---------------------------------------------------------------------------------------------- the image model
def build_network(n_classes: int = len(CLASSES), n_features: int = len(FEATURES)):
    """The recogniser's network: four 3×3 convolutions (batch norm, ReLU; the first with stride 2, each followed by a
    2×2 max-pool but the last: 64 → 32 → 16 → 8 → 4 px) on the masked RGB crop and its mask, averaged, joined by the
    geometric features, then two linear layers to one logit per class (~0.12 M parameters, ~4 M multiply-adds)."""
    import torch
    from torch import nn

    def conv(i: int, o: int, stride: int = 1) -> list:
        return [nn.Conv2d(i, o, 3, stride, 1, bias=False), nn.BatchNorm2d(o), nn.ReLU(inplace=True)]

    class RecognizerNet(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.image = nn.Sequential(
                *conv(4, 16, 2),
                nn.MaxPool2d(2),
                *conv(16, 32),
                nn.MaxPool2d(2),
                *conv(32, 64),
                nn.MaxPool2d(2),
                *conv(64, 128),
                nn.AdaptiveAvgPool2d(1),
                nn.Flatten(),
            )
            self.geometry = nn.Sequential(nn.Linear(n_features, 32), nn.ReLU(inplace=True))
            self.head = nn.Sequential(
                nn.Linear(160, 128), nn.ReLU(inplace=True), nn.Dropout(0.2), nn.Linear(128, n_classes)
            )

        def forward(self, images: torch.Tensor, features: torch.Tensor) -> torch.Tensor:
            x = images.float() / 255.0 - 0.5
            return self.head(torch.cat([self.image(x), self.geometry(features)], dim=1))

    return RecognizerNet()


def crop_proposal(rgb: NDArray[np.uint8], proposal: Proposal, size: int = CROP_SIZE) -> NDArray[np.uint8]:
    """(4, size, size) uint8: the square around the proposal's box, its pixels' colour (grey outside its mask) and
    the mask (255 inside), resampled to ``size``."""
    import torch
    import torch.nn.functional as F

    H, W = proposal.mask.shape
    x0, y0, x1, y1 = proposal.box
    side = max(x1 - x0, y1 - y0) * (1.0 + CROP_MARGIN) + 4.0
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    c0, r0 = int(round(cx - side / 2)), int(round(cy - side / 2))
    n = int(round(side))
    out = np.zeros((4, n, n), np.uint8)
    out[:3] = 128
    rs, cs = slice(max(0, r0), min(H, r0 + n)), slice(max(0, c0), min(W, c0 + n))
    ors, ocs = slice(rs.start - r0, rs.stop - r0), slice(cs.start - c0, cs.stop - c0)
    m = proposal.mask[rs, cs]
    patch = np.where(m[..., None], rgb[rs, cs], 128).astype(np.uint8)
    out[:3, ors, ocs] = patch.transpose(2, 0, 1)
    out[3, ors, ocs] = m * 255
    t = torch.from_numpy(out).float()[None]
    t = F.interpolate(t, size=(size, size), mode="bilinear", antialias=True, align_corners=False)
    return t[0].round().clamp(0, 255).to(torch.uint8).numpy()


def proposal_features(proposal: Proposal) -> NDArray[np.float32]:
    """The geometric inputs (``FEATURES``), scaled."""
    raw = (
        proposal.height,
        proposal.base,
        proposal.extent[0],
        proposal.extent[1],
        proposal.distance,
        float(proposal.occluded),
    )
    return (np.asarray(raw, np.float32) / np.asarray(FEATURE_SCALE, np.float32)).astype(np.float32)


def shipped_weights() -> Path:
    """The recogniser's weights inside the package."""
    return Path(str(resources.files("hero.perception") / "models" / WEIGHTS_FILE))


class Recognizer:
    """The trained network (from ``path``, default the shipped weights): class probabilities per proposal.

    Inference runs on ``num_threads`` torch threads (restored afterwards), as the sentence embedder does."""

    def __init__(self, path: str | Path | None = None, num_threads: int = 1):
        import torch

        p = Path(path).expanduser() if path is not None else shipped_weights()
        if not p.is_file():
            raise ModelNotFoundError(f"recogniser weights not found: {p} (train them with `hero train recognizer`)")
        try:
            ckpt = torch.load(p, map_location="cpu", weights_only=True)
        except (RuntimeError, ValueError, EOFError, pickle.UnpicklingError) as exc:  # not a torch checkpoint
            raise InvalidInputError(f"{p} is not a recogniser checkpoint: {exc}") from None
        if tuple(ckpt.get("classes", ())) != CLASSES or tuple(ckpt.get("features", ())) != FEATURES:
            raise InvalidInputError(
                f"{p} was trained for other classes or inputs than this catalogue's "
                f"({len(CLASSES)} classes, features {FEATURES}); retrain with `hero train recognizer`"
            )
        self.path = p
        self.crop_size = int(ckpt["crop_size"])
        self.meta = dict(ckpt.get("meta", {}))
        self.net = build_network()
        self.net.load_state_dict(ckpt["state_dict"])
        self.net.eval()
        self.num_threads = num_threads

    def probabilities(self, images: NDArray[np.uint8], features: NDArray[np.float32]) -> NDArray[np.float64]:
        """(N, len(CLASSES)) class probabilities for N crops and their features."""
        import torch

        if len(images) == 0:
            return np.zeros((0, len(CLASSES)))
        with _torch_threads(self.num_threads), torch.inference_mode():
            logits = self.net(torch.from_numpy(np.ascontiguousarray(images)), torch.from_numpy(features))
            return torch.softmax(logits, dim=1).double().numpy()

    def recognise(self, rgb: NDArray[np.uint8], proposals: list[Proposal]) -> NDArray[np.float64]:
        """Class probabilities of each proposal in the colour image ``rgb``."""
        if not proposals:
            return np.zeros((0, len(CLASSES)))
        with _torch_threads(self.num_threads):  # the crops' resampling too: more threads than free cores are slower
            images = np.stack([crop_proposal(rgb, p, self.crop_size) for p in proposals])
        return self.probabilities(images, np.stack([proposal_features(p) for p in proposals]))


@contextmanager
def _torch_threads(n: int) -> Iterator[None]:
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)


@lru_cache(maxsize=2)
def _load_recognizer(path: str | None) -> Recognizer:
    return Recognizer(path)


# ---------------------------------------------------------------------------------------------- words
def description_phrases(description: str) -> list[str]:
    """The description whole, then each of its clauses (split at , : ;)."""
    parts = [p.strip() for p in re.split(r"[,:;]", description) if p.strip()]
    return list(dict.fromkeys([description.strip()] + parts))


class DescriptionMatcher:
    """Similarity of a query to each catalogue object's description — the best of the whole and its clauses, since a
    short query matches a clause better ("coke can" — "a red Coca-Cola soda can") — and to the things
    ``NOT_IN_CATALOGUE``, with the MiniLM sentence embedding; the catalogue's query strings are never used."""

    def __init__(self, embedder: SentenceEmbedder | None = None, others: tuple[str, ...] = NOT_IN_CATALOGUE):
        self.embedder = embedder or SentenceEmbedder()
        self.phrases = [description_phrases(o.description) for o in OBJECTS]
        self.others = others

    def warm_up(self) -> None:
        self.embedder.embed([p for ps in self.phrases for p in ps] + list(self.others))

    def similarities(self, query: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(catalogue object similarities in ``OBJECTS`` order, similarities to ``others``)."""
        flat = [p for ps in self.phrases for p in ps]
        sim = self.embedder.similarity(check_query(query), flat + list(self.others))
        cat, k = [], 0
        for ps in self.phrases:
            cat.append(sim[k : k + len(ps)].max())
            k += len(ps)
        return np.array(cat), sim[k:]


# ---------------------------------------------------------------------------------------------- the detector
@dataclass(frozen=True)
class MatchConfig:
    # the query's similarity to the detected object's description must reach this: below it the query names nothing
    # the catalogue describes (ours: docs/perception.md gives the measured similarities)
    min_similarity: float = 0.45
    # the words' probability that the query names a catalogue object at all, against the things not in it
    min_catalogue: float = 0.5
    # a proposal is detected when it is at least this likely, relative to the query's likeliest catalogue object, to
    # be what the query names (recognition × words)
    min_score: float = 0.3
    # softmax temperature over the similarities: a lead of 0.1 is a factor e² ≈ 7.4 in the words' probability
    temperature: float = 0.05

    def __post_init__(self) -> None:
        if not -1.0 <= self.min_similarity <= 1.0:
            raise InvalidInputError(f"min_similarity must lie in [-1, 1], got {self.min_similarity}")
        for name in ("min_catalogue", "min_score"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise InvalidInputError(f"{name} must lie in [0, 1], got {getattr(self, name)}")
        if not 0.001 <= self.temperature <= 1.0:
            raise InvalidInputError(f"temperature must lie in [0.001, 1], got {self.temperature}")


@dataclass(frozen=True)
class QueryReading:
    """What the words say: the probability that the query names each catalogue object (given that it names one), the
    probability that it names a catalogue object at all, and the similarities."""

    names: NDArray[np.float64]  # over OBJECTS, sums to 1
    catalogue: float
    similarity: NDArray[np.float64]  # over OBJECTS

    @classmethod
    def of(cls, matcher: DescriptionMatcher, query: str, temperature: float) -> QueryReading:
        cat, others = matcher.similarities(query)
        z = np.r_[cat, others] / temperature
        w = np.exp(z - z.max())
        w /= w.sum()
        p_cat = float(w[: len(cat)].sum())
        return cls(w[: len(cat)] / max(p_cat, 1e-300), p_cat, cat)


@dataclass(eq=False)
class Candidate:
    """A proposal with what the recogniser and the words make of it."""

    proposal: Proposal
    probabilities: NDArray[np.float64]  # over CLASSES
    label: str  # the catalogue object it most likely is, given the query
    score: float  # how likely it is what the query names, relative to the query's likeliest catalogue object
    similarity: float  # the query's similarity to that object's description
    catalogue: float  # the words' probability that the query names a catalogue object at all


@dataclass
class EmbeddedDetector:
    """Proposals from depth, recognised from pixels, matched to the query (see the module docstring).

    ``detect`` takes the table when the pipeline has fitted it (``uses_table``); the proposals and their
    recognition are kept for the last frame, so more queries on one image cost only the words."""

    recognizer: Recognizer | None = None  # None: the shipped weights, loaded on first use
    matcher: DescriptionMatcher = field(default_factory=DescriptionMatcher)
    match: MatchConfig = field(default_factory=MatchConfig)
    proposals: ProposalConfig = field(default_factory=ProposalConfig)
    table: TableFitConfig = field(default_factory=TableFitConfig)
    uses_table = True

    def __post_init__(self) -> None:
        self._last: tuple[object, object, list[Proposal], NDArray] | None = None
        self.timings: dict[str, float] = {}

    def warm_up(self) -> None:
        """Load the network and embed every description and name once."""
        self._net()
        self.matcher.warm_up()

    def _net(self) -> Recognizer:
        if self.recognizer is None:
            self.recognizer = _load_recognizer(None)
        return self.recognizer

    def seen(self, frame: RGBDFrame, table: TableEstimate | None = None) -> tuple[list[Proposal], NDArray]:
        """The frame's proposals and their class probabilities (cached for the last frame)."""
        if self._last is not None and self._last[0] is frame.depth and self._last[1] is frame.rgb:
            return self._last[2], self._last[3]
        t = time.perf_counter()
        if table is None:
            table = fit_table(frame, self.table)
        props = propose_objects(frame, table, self.proposals)
        t1 = time.perf_counter()
        probs = self._net().recognise(frame.rgb, props)
        self.timings = {"proposals": t1 - t, "recognition": time.perf_counter() - t1}
        self._last = (frame.depth, frame.rgb, props, probs)
        return props, probs

    def candidates(self, frame: RGBDFrame, query: str, table: TableEstimate | None = None) -> list[Candidate]:
        """Every proposal scored against the query, best first, with no threshold applied."""
        props, probs = self.seen(frame, table)
        if not props:
            return []
        words = QueryReading.of(self.matcher, query, self.match.temperature)
        joint = probs[:, : len(OBJECTS)] * words.names[None, :]
        top = float(words.names.max())
        out = []
        for p, pr, j in zip(props, probs, joint):
            c = int(np.argmax(j))
            out.append(
                Candidate(p, pr, OBJECTS[c].name, float(j.sum()) / top, float(words.similarity[c]), words.catalogue)
            )
        return sorted(out, key=lambda c: -c.score)

    def detect(self, frame: RGBDFrame, query: str, table: TableEstimate | None = None) -> list[Detection]:
        m = self.match
        return [
            Detection(c.proposal.box, c.score, c.label, c.proposal.mask)
            for c in self.candidates(frame, query, table)
            if c.score >= m.min_score and c.similarity >= m.min_similarity and c.catalogue >= m.min_catalogue
        ]

    def scores(self, frame: RGBDFrame, query: str) -> list[tuple[str, float, tuple[float, float, float, float]]]:
        """(label, score, box) of every proposal, best first (the refusal's hint)."""
        return [(c.label, c.score, c.proposal.box) for c in self.candidates(frame, query)]


def embedded_pipeline(weights: str | Path | None = None, **kw):
    """The perception pipeline with the embedded detector (its masks are the proposals')."""
    from hero.perception.grasp_proposer import AntipodalGraspProposer
    from hero.perception.pipeline import PerceptionPipeline

    try:
        rec = _load_recognizer(None if weights is None else str(weights))
    except ImportError as exc:
        raise HeroError(f"the embedded perception needs torch (pip install -e '.[perception]'): {exc}") from exc
    return PerceptionPipeline(EmbeddedDetector(rec), None, AntipodalGraspProposer(), **kw)


def read_meta(path: str | Path | None = None) -> dict:
    """The training record stored beside the weights (``recognizer.json``), or {} if there is none."""
    p = (Path(path) if path is not None else shipped_weights()).with_suffix(".json")
    return json.loads(p.read_text()) if p.is_file() else {}
