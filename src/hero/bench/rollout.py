"""Run a tracker on the simulated plant along a reference and log what happened (tests, the speed benchmark).

ΔE_t comes from the nominal palm FK of the measured joints; the base pose estimate defaults to the plant's true
pelvis pose (a perfect odometry, world == heading at t = 0: an oracle, for isolating the tracker) and can be
replaced by any estimator callable. The true poses are read only for the log and that oracle.
"""

from __future__ import annotations

import inspect
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hero.control.stance import StanceModel
from hero.control.tracker import History, Tracker, TrackerInput
from hero.geometry.se3 import inverse, inverse_compose
from hero.planning.trajectory import ReferenceTrajectory
from hero.robot.g1 import Hand
from hero.robot.interface import Proprioception
from hero.sim.plant import Plant


@dataclass
class RolloutLog:
    """Per-step records of a rollout (index k = after the k-th command)."""

    time: np.ndarray  # (N,)
    q: np.ndarray  # (N, 29) measured joints before the command
    q_target: np.ndarray  # (N, 29)
    tau_ff: np.ndarray  # (N, 29)
    T_world_pelvis: np.ndarray  # (N, 4, 4) true, after the command
    T_world_palm: dict[Hand, np.ndarray]  # (N, 4, 4) true
    T_pelvis_palm: dict[Hand, np.ndarray]  # (N, 4, 4) true palm in the true pelvis frame
    ee_ref: dict[Hand, np.ndarray]  # (N, 4, 4) the reference ee_t of the step
    T_heading_pelvis_ref: np.ndarray  # (N, 4, 4) the reference pelvis pose of the step
    step_seconds: np.ndarray  # (N,) wall time of tracker.step (for speed reports, not for tests)
    fell: bool
    fell_at: int | None  # first step after which the plant reported a fall

    @property
    def steps(self) -> int:
        return int(self.time.shape[0])

    def T_world_palm_expected(self, hand: Hand) -> np.ndarray:
        """Where the reference puts the palm in the world: ref.T_heading_pelvis · ee_t."""
        return self.T_heading_pelvis_ref @ self.ee_ref[hand]


def rollout(
    plant: Plant,
    tracker: Tracker,
    reference: ReferenceTrajectory,
    steps: int,
    odometry: Callable[[Plant, Proprioception], np.ndarray] | None = None,
    stance: StanceModel | None = None,
    hand_closure: dict[Hand, float] | None = None,
    stop_on_fall: bool = True,
) -> RolloutLog:
    """Reset ``tracker`` on the plant's current state and run ``steps`` control steps along ``reference``."""
    odo = odometry or (lambda p, _obs: p.privileged.pelvis_pose())
    fk = stance or StanceModel(tracker_robot(tracker))
    closure = hand_closure or {h: 0.0 for h in Hand}
    truth = plant.privileged
    obs = plant.read()
    if len(inspect.signature(tracker.reset).parameters) >= 2:
        tracker.reset(obs, odo(plant, obs))  # type: ignore[call-arg]
    else:
        tracker.reset(obs)
    hist = History()
    rec: dict[str, list] = {k: [] for k in ("t", "q", "qt", "tau", "pel", "dt", "ref_pel")}
    palm_w = {h: [] for h in Hand}
    palm_p = {h: [] for h in Hand}
    ee = {h: [] for h in Hand}
    fell_at = None
    for k in range(steps):
        ref = reference.at(k)
        fk.set_configuration(np.eye(4), obs.q, obs.q_hands)
        delta = {h: inverse_compose(fk.palm_pose_in_pelvis(h), ref.T_pelvis_palm[h]) for h in ref.T_pelvis_palm}
        inp = TrackerInput(
            obs=obs,
            ref=ref,
            delta_ee=delta,
            T_heading_pelvis=odo(plant, obs),
            obs_history=tuple(hist.obs),
            action_history=tuple(hist.actions),
            hand_closure=closure,
        )
        t0 = time.perf_counter()
        cmd = tracker.step(inp)
        rec["dt"].append(time.perf_counter() - t0)
        plant.send(cmd)
        hist.push(obs, cmd)
        rec["t"].append(plant.time)
        rec["q"].append(obs.q)
        rec["qt"].append(cmd.q_target)
        rec["tau"].append(cmd.tau_ff)
        T_wp = truth.pelvis_pose()
        rec["pel"].append(T_wp)
        rec["ref_pel"].append(ref.T_heading_pelvis)
        for h in Hand:
            T = truth.palm_pose(h)
            palm_w[h].append(T)
            palm_p[h].append(inverse(T_wp) @ T)
            ee[h].append(ref.T_pelvis_palm.get(h, np.full((4, 4), np.nan)))
        obs = plant.read()
        if fell_at is None and truth.fell():
            fell_at = k
            if stop_on_fall:
                break
    stack = lambda xs: np.array(xs)  # noqa: E731
    return RolloutLog(
        time=stack(rec["t"]),
        q=stack(rec["q"]),
        q_target=stack(rec["qt"]),
        tau_ff=stack(rec["tau"]),
        T_world_pelvis=stack(rec["pel"]),
        T_world_palm={h: stack(v) for h, v in palm_w.items()},
        T_pelvis_palm={h: stack(v) for h, v in palm_p.items()},
        ee_ref={h: stack(v) for h, v in ee.items()},
        T_heading_pelvis_ref=stack(rec["ref_pel"]),
        step_seconds=stack(rec["dt"]),
        fell=fell_at is not None,
        fell_at=fell_at,
    )


def tracker_robot(tracker: Tracker):
    """The nominal RobotModel a tracker carries (shares its compiled model), or None."""
    balance = getattr(tracker, "balance", None)
    return getattr(balance, "robot", None)
