"""The perception chain end to end: query + RGB-D frame → detection → mask → object cloud → grasp
proposals → selection → Dex-3 palm target, with the time each stage took.

Each stage sits behind a small interface: the embedded default, open-vocabulary models from local weights, or the
simulator-backed oracle (``perception.oracle``) as an upper bound.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from hero.errors import NoGraspError, NoMatchError, PerceptionError
from hero.perception.detector import Detection, Detector, check_query
from hero.perception.grasp_proposer import Grasp, GraspContext, GraspProposer
from hero.perception.pointcloud import PointCloud, cloud_from_frame, support_height
from hero.perception.retarget import Dex3Grasp, RetargetConfig, retarget_to_dex3
from hero.perception.segmenter import Segmenter
from hero.perception.selection import ObjectGeometry, Selection, SelectionConfig, choose_hand, select_grasp
from hero.perception.table import TableEstimate, TableFitConfig, fit_table
from hero.robot.camera import RGBDFrame
from hero.robot.g1 import Hand


@dataclass(eq=False)
class PerceptionResult:
    query: str
    detections: list[Detection]
    detection: Detection
    mask: NDArray[np.bool_]
    object_cloud: PointCloud
    geometry: ObjectGeometry
    grasps: list[Grasp]
    selection: Selection
    dex3: Dex3Grasp
    table: TableEstimate
    timings: dict[str, float] = field(default_factory=dict)  # seconds per stage

    @property
    def perception_time(self) -> float:
        """Detect + segment + cloud + table + propose + select: the time from an image to a grasp, seconds."""
        t = self.timings
        return t["detect"] + t["segment"] + t["cloud"] + t["table"] + t["propose"] + t["select"]

    def summary(self) -> dict:
        """JSON-ready description of the result."""
        d = self.dex3
        return {
            "query": self.query,
            "object": self.detection.label,
            "detection": {
                "box_xyxy": [round(v, 1) for v in self.detection.box],
                "score": round(self.detection.score, 4),
            },
            "candidates": [{"label": x.label, "score": round(x.score, 4)} for x in self.detections],
            "mask_pixels": int(self.mask.sum()),
            "object_points": len(self.object_cloud),
            "object_height_m": round(self.geometry.height, 4),
            "support_height_base_m": round(self.geometry.support_height, 4),
            "grasps_proposed": len(self.grasps),
            "filter_counts": self.selection.counts,
            "grasp": {
                "T_base_grasp": np.round(self.selection.grasp.T_base_grasp, 5).tolist(),
                "width_m": round(self.selection.grasp.width, 4),
                "score": round(self.selection.grasp.score, 4),
            },
            "hand": d.hand.value,
            "T_base_palm": np.round(d.T_base_palm, 5).tolist(),
            "T_base_pregrasp": np.round(d.T_base_pregrasp, 5).tolist(),
            "pregrasp_required": d.pregrasp_required,
            "palm_yaw_deg": round(d.yaw_deg, 2),
            "yaw_clipped": d.yaw_clipped,
            "finger_closure": d.closure,
            "timings_s": {k: round(v, 4) for k, v in self.timings.items()},
            "perception_time_s": round(self.perception_time, 4),
        }


@dataclass
class PerceptionPipeline:
    detector: Detector
    segmenter: Segmenter | None  # None: the detector's own masks
    proposer: GraspProposer
    selection: SelectionConfig = field(default_factory=SelectionConfig)
    retarget: RetargetConfig = field(default_factory=RetargetConfig)
    table: TableFitConfig = field(default_factory=TableFitConfig)
    scene_stride: int = 2  # every 2nd row/column of the rest of the view for support and collision checks

    def warm_up(self) -> None:
        warm = getattr(self.detector, "warm_up", None)
        if warm is not None:
            warm()

    def perceive(
        self,
        frame: RGBDFrame,
        query: str,
        timings: dict[str, float] | None = None,
        table: TableEstimate | None = None,
        floor_height: float | None = None,
    ) -> tuple[list[Detection], Detection, NDArray[np.bool_]]:
        """Detection and mask of the queried object; NoMatchError when nothing in view matches.

        Stages that work on the table (the embedded detector, the box segmenter from depth: ``uses_table``) get
        ``table``, fitted here when not given."""
        timings = {} if timings is None else timings
        q = check_query(query)
        needs_table = getattr(self.detector, "uses_table", False) or getattr(self.segmenter, "uses_table", False)
        if table is None and needs_table:
            t = time.perf_counter()
            table = fit_table(frame, self.table, floor_height)
            timings["table"] = time.perf_counter() - t
        on_table = {"table": table} if getattr(self.detector, "uses_table", False) else {}
        t = time.perf_counter()
        dets = self.detector.detect(frame, q, **on_table)
        timings["detect"] = time.perf_counter() - t
        if not dets:
            best = None
            scores = getattr(self.detector, "scores", None)
            if scores is not None:
                ranked = scores(frame, q)
                best = ranked[0] if ranked else None
            hint = f" (best candidate: {best[0]}, score {best[1]:.2f})" if best else " (no object in view)"
            raise NoMatchError(
                f"no object in view matches {q!r}{hint}",
                best_score=best[1] if best else None,
                best_label=best[0] if best else None,
            )
        det = dets[0]
        t = time.perf_counter()
        if self.segmenter is None:
            if det.mask is None:
                raise PerceptionError(f"the detector gave no mask for {det.label!r} and the pipeline has no segmenter")
            mask = det.mask
        elif getattr(self.segmenter, "uses_table", False):
            mask = self.segmenter.segment(frame, det.box, table=table)
        else:
            mask = self.segmenter.segment(frame, det.box)
        timings["segment"] = time.perf_counter() - t
        return dets, det, mask

    def run(
        self,
        frame: RGBDFrame,
        query: str,
        palm_positions_base: dict[Hand, NDArray] | None = None,
        floor_height: float | None = None,
    ) -> PerceptionResult:
        """The whole chain. ``palm_positions_base`` (where each palm is now, e.g. from FK) informs the side
        filter and the pre-grasp; without it a palm 0.25 m to the hand's side of the base is assumed.
        ``floor_height``: the floor along up in the base frame, when the robot knows it (the table fit)."""
        timings: dict[str, float] = {}
        t = time.perf_counter()
        table = fit_table(frame, self.table, floor_height)
        timings["table"] = time.perf_counter() - t
        dets, det, mask = self.perceive(frame, query, timings, table)
        t = time.perf_counter()
        obj = cloud_from_frame(frame, mask)
        if len(obj) < 10:
            raise PerceptionError(f"the mask of {det.label!r} has only {len(obj)} valid depth points")
        rest = cloud_from_frame(frame, ~mask, stride=self.scene_stride)
        h_support = support_height(rest.points, obj.points, frame.up_base)
        geometry = ObjectGeometry.from_points(obj.points, frame.up_base, h_support)
        timings["cloud"] = time.perf_counter() - t
        t = time.perf_counter()
        ctx = GraspContext(obj.points, rest.points, frame.T_base_camera[:3, 3], frame.up_base, h_support)
        grasps = self.proposer.propose(ctx)
        timings["propose"] = time.perf_counter() - t
        if not grasps:
            raise NoGraspError(f"no collision-free antipodal grasp on {det.label!r}")
        t = time.perf_counter()
        # the hand on the object's side; the other one when every grasp approaches from the side opposite
        # it (ours: a standing box turned towards the body can be grasped only along its length)
        first = choose_hand(geometry, self.selection)
        palms = palm_positions_base or {}
        errors = []
        for hand in (first, first.other):
            palm = palms.get(hand, np.array([0.1, 0.25 * hand.sign, 0.0]))
            try:
                sel = select_grasp(grasps, geometry, hand, palm, self.selection)
                break
            except NoGraspError as exc:
                errors.append(f"{hand.value} hand: {exc}")
        else:
            raise NoGraspError("; ".join(errors))
        timings["select"] = time.perf_counter() - t
        t = time.perf_counter()
        dex3 = retarget_to_dex3(sel.grasp, hand, palm, self.retarget)
        timings["retarget"] = time.perf_counter() - t
        return PerceptionResult(check_query(query), dets, det, mask, obj, geometry, grasps, sel, dex3, table, timings)


def project(points_base: NDArray, frame: RGBDFrame) -> NDArray[np.float64]:
    """Pixel coordinates (u, v) of base-frame points in the frame's image (NaN behind the camera)."""
    T = frame.T_base_camera
    p = (np.atleast_2d(points_base) - T[:3, 3]) @ T[:3, :3]
    K = frame.intrinsics
    with np.errstate(invalid="ignore", divide="ignore"):
        uv = np.stack([K.fx * p[:, 0] / p[:, 2] + K.cx, K.fy * p[:, 1] / p[:, 2] + K.cy], axis=1)
    uv[p[:, 2] <= 0] = np.nan
    return uv


def annotate(frame: RGBDFrame, result: PerceptionResult) -> NDArray[np.uint8]:
    """The colour image with the mask tinted, the detection box and label, the chosen jaw grasp (contacts
    and approach) and the Dex-3 palm target drawn on it."""
    from PIL import Image, ImageDraw

    img = frame.rgb.astype(float)
    img[result.mask] = 0.55 * img[result.mask] + 0.45 * np.array([40, 220, 255])
    im = Image.fromarray(img.astype(np.uint8))
    dr = ImageDraw.Draw(im)
    x0, y0, x1, y1 = result.detection.box
    dr.rectangle([x0, y0, x1 - 1, y1 - 1], outline=(255, 230, 0), width=2)
    dr.text((x0 + 3, max(0, y0 - 12)), f"{result.detection.label} {result.detection.score:.2f}", fill=(255, 230, 0))
    g = result.selection.grasp
    c, a, y = g.position, g.approach, g.closing_axis
    pts = project(np.array([c - y * g.width / 2, c + y * g.width / 2, c - a * 0.06, c]), frame)
    if np.all(np.isfinite(pts)):
        l, r, back, ctr = (tuple(p) for p in pts)
        dr.line([l, r], fill=(255, 40, 40), width=3)
        dr.line([back, ctr], fill=(255, 40, 200), width=2)
        for p in (l, r):
            dr.ellipse([p[0] - 3, p[1] - 3, p[0] + 3, p[1] + 3], fill=(255, 40, 40))
    palm = project(result.dex3.T_base_palm[:3, 3], frame)[0]
    if np.all(np.isfinite(palm)):
        dr.ellipse([palm[0] - 4, palm[1] - 4, palm[0] + 4, palm[1] + 4], outline=(60, 255, 60), width=2)
        dr.text((palm[0] + 6, palm[1] - 6), f"{result.dex3.hand.value} palm", fill=(60, 255, 60))
    return np.asarray(im)
