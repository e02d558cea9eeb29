"""A grasp over DDS: the grasp task on a :class:`~hero.deploy.real_g1.RealG1` with its head camera, inside the
bring-up.

The robot side is the in-process task's own code (:class:`hero.tasks.grasp.GraspEpisode`) on the robot interface:
encoders, IMU and the head camera's frames (the simulator server's rendered frames, the D435i, or a recording).
The judge is the only part that differs: against ``hero sim-server --truth-log`` the simulator's true object pose,
palm poses and contacts are read from that log as it is written (:class:`TruthLogGraspJudge`; in lock-step each
acknowledged state has its truth line already written), so the trial is judged exactly as in process; on a real
robot there is no truth (:class:`UnjudgedGrasp`) and the result says so.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np

from hero.errors import InvalidInputError
from hero.geometry import make_pose, matrix_from_quat, pose_error
from hero.robot.g1 import Hand
from hero.tasks.judging import SceneChecks


def _pose(v: list[float]) -> np.ndarray:
    return make_pose(matrix_from_quat(np.asarray(v[3:7], float)), np.asarray(v[:3], float))


class TruthLogTail:
    """The simulator server's truth log (JSONL) read as it grows: its ``scene`` line and the latest step line."""

    def __init__(self, path: str | Path):
        p = Path(path)
        if not p.is_file():
            raise InvalidInputError(f"truth log not found: {p} (start `hero sim-server` with --truth-log)")
        self.path = p
        self._file = p.open()
        self._partial = ""
        self.scene: dict | None = None
        self.line: dict | None = None
        self.update()
        if self.scene is None:
            raise InvalidInputError(f"{p} has no scene line: is it a truth log of `hero sim-server --truth-log`?")

    def update(self) -> dict | None:
        """Read what was written since the last call; the latest step line."""
        for raw in self._file:
            if not raw.endswith("\n"):  # a line still being written
                self._partial += raw
                break
            raw, self._partial = self._partial + raw, ""
            try:
                row = json.loads(raw)
            except json.JSONDecodeError:
                continue
            if row.get("event") == "scene":
                self.scene = row
            elif row.get("event") == "reset":
                self.line = None
            elif "event" not in row:
                self.line = row
        return self.line

    def latest(self) -> dict:
        row = self.update()
        if row is None:
            raise InvalidInputError(
                f"{self.path} has no step line yet: is it the truth log of the server this robot talks to?"
            )
        return row

    def close(self) -> None:
        self._file.close()


class TruthLogGraspJudge(SceneChecks):
    """:class:`hero.tasks.judging.GraspJudge` from the simulator server's truth log: the target object's pose, the
    true palms, contacts with each hand, the fall flag — at the latest step the server simulated."""

    judged = True

    def __init__(self, tail: TruthLogTail, setup):
        super().__init__(setup)
        self.tail = tail
        row = tail.latest()
        if "object" not in row:
            raise InvalidInputError(
                f"{tail.path} records no object: the server serves the {tail.scene.get('scene')!r} scene, not a "
                "grasp scene (`hero sim-server --scene standard`)"
            )

    def object_pose(self) -> np.ndarray:
        return _pose(self.tail.latest()["object"])

    def palm_position(self, hand: Hand) -> np.ndarray:
        return np.asarray(self.tail.latest()[f"palm_{hand.value}"][:3], float)

    def palm_error(self, hand: Hand, T_heading_grasp: np.ndarray, T_world_heading: np.ndarray) -> tuple[float, float]:
        return pose_error(_pose(self.tail.latest()[f"palm_{hand.value}"]), T_world_heading @ T_heading_grasp)

    def heading_frame(self) -> np.ndarray:
        return _pose(self.tail.latest()["heading"])

    def in_hand(self, hand: Hand) -> bool:
        return bool(self.tail.latest()[f"in_hand_{hand.value}"])

    def fell(self) -> bool:
        return bool(self.tail.latest()["fell"])


class UnjudgedGrasp:
    """A real robot: nothing but the robot's own view. The trial runs to its end; success and every truth error
    stay unknown (the result's ``judged`` is False). The safety supervisor, not a judge, stops a fall."""

    judged = False
    setup = None

    def object_pose(self) -> np.ndarray:
        return np.full((4, 4), np.nan)

    def palm_position(self, hand: Hand) -> np.ndarray:
        return np.full(3, np.nan)

    def palm_error(self, hand: Hand, T_heading_grasp: np.ndarray, T_world_heading: np.ndarray) -> tuple[float, float]:
        return float("nan"), float("nan")

    def heading_frame(self) -> np.ndarray:
        return np.eye(4)

    def in_hand(self, hand: Hand) -> bool:
        return False

    def knocked(self, object0: np.ndarray, shift_limit: float, tilt_limit: float) -> str:
        return ""

    def fell(self) -> bool:
        return False

    def chose_target(self, T_base_grasp, T_heading_pelvis, T_world_heading) -> None:
        return None

    def table_errors(self, height: float, edge_x: float) -> tuple[float, float]:
        return float("nan"), float("nan")


class FreshFrames:
    """A head camera whose frames are no older than ``max_age`` seconds of robot time (the simulator server's frames
    are stamped with simulated time; a lock-step server renders every few control periods)."""

    def __init__(self, camera, robot, max_age: float):
        self.camera, self.robot, self.max_age = camera, robot, max_age

    @property
    def intrinsics(self):
        return self.camera.intrinsics

    def capture(self):
        return self.camera.capture(newer_than=self.robot.time - self.max_age)

    def close(self) -> None:
        self.camera.close()


def server_setup(tail: TruthLogTail, scene: str):
    """The scene the server serves (from its truth log's scene line), checked against the one asked for."""
    from hero.sim.grasp_scenes import make_setup

    served = tail.scene.get("scene")
    if "target" not in tail.scene:
        raise InvalidInputError(
            f"the simulator server serves the {served!r} scene, which has no object to grasp; start it with a grasp "
            "scene, e.g. `hero sim-server --scene standard --camera-hz 10 --truth-log …`"
        )
    if served != scene:
        raise InvalidInputError(
            f"the simulator server serves the {served!r} scene, not {scene!r}: pass --scene {served}"
        )
    return make_setup(served, seed=int(tail.scene.get("scene_seed", 0)))


def grasp_task(cfg, truth_log: str | None, setup=None, on_phase: Callable[[str, dict], None] | None = None):
    """The task the bring-up runs: ``task(robot) -> (GraspResult, GraspLog, PerceptionResult, RGBDFrame)``."""

    def task(robot):
        from hero.tasks.grasp import GraspEpisode

        tail = TruthLogTail(truth_log) if truth_log is not None else None
        try:
            judge = TruthLogGraspJudge(tail, setup) if tail is not None else UnjudgedGrasp()
            episode = GraspEpisode(cfg, setup=setup, robot=robot, judge=judge)
            return episode.run(on_phase=on_phase)
        finally:
            if tail is not None:
                tail.close()

    return task


def run_grasp(cfg, robot_cfg, bringup_cfg, camera, truth_log: str | None, setup=None, on_phase=None, on_bringup=None):
    """Connect, bring up, grasp, return, damp; what the grasp task returned."""
    from hero.deploy.bringup import BringUp
    from hero.deploy.real_g1 import RealG1

    with RealG1(robot_cfg, camera=camera) as robot:
        if hasattr(camera, "robot"):
            camera.robot = robot
        return BringUp(robot, cfg.controller, bringup_cfg, on_phase=on_bringup).run(
            grasp_task(cfg, truth_log, setup, on_phase)
        )
