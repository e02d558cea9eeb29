"""The tracker interface: state + references → 29 joint position targets (+ feed-forward torques).

The inputs carry everything the paper's policy π_t takes (§3.1): s_t (proprioception), h_t (reference base
height), q_t (reference upper-body joints), ΔE_t (residual EE error), v_t (locomotion command), and five
steps of state and action history, so a learned policy can plug in beside the model-based trackers.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from hero.planning.trajectory import ReferencePoint
from hero.robot.g1 import Hand
from hero.robot.interface import JointCommand, Proprioception

HISTORY_LENGTH = 5  # paper §3.1: s_{t−5:t−1}, a_{t−5:t−1}


@dataclass
class TrackerInput:
    obs: Proprioception  # s_t
    ref: ReferencePoint  # h_t = ref.base_height, q_t = ref.q_upper, ee_t = ref.T_pelvis_palm
    delta_ee: dict[Hand, np.ndarray]  # ΔE_t = f_EE(x_t) ⊖ ee_t per hand (4×4, pelvis frame)
    T_heading_pelvis: np.ndarray  # base pose estimate from the estimator interface (odometry)
    velocity_command: np.ndarray = field(default_factory=lambda: np.zeros(3))  # v_t: vx, vy, yaw rate
    obs_history: tuple[Proprioception, ...] = ()  # oldest first, at most HISTORY_LENGTH
    action_history: tuple[JointCommand, ...] = ()
    hand_closure: dict[Hand, float] = field(default_factory=lambda: {Hand.LEFT: 0.0, Hand.RIGHT: 0.0})
    # True on the first step of a new reference planned from the measured state (a replan): integral
    # corrections built against the old reference no longer apply.
    reference_restarted: bool = False


class Tracker(Protocol):
    name: str

    def reset(self, obs: Proprioception, T_heading_pelvis: np.ndarray | None = None) -> None:
        """Called before the first step of each new goal, with the base pose estimate when there is one."""
        ...

    def step(self, inp: TrackerInput) -> JointCommand:
        """One 50 Hz control step."""
        ...


class History:
    """Rolling state/action history of fixed length for TrackerInput."""

    def __init__(self, length: int = HISTORY_LENGTH):
        self.obs: deque[Proprioception] = deque(maxlen=length)
        self.actions: deque[JointCommand] = deque(maxlen=length)

    def push(self, obs: Proprioception, action: JointCommand) -> None:
        self.obs.append(obs)
        self.actions.append(action)
