"""The reference a tracker follows: whole-body joints, base height and palm poses at 50 Hz."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hero.robot.g1 import Hand


@dataclass(frozen=True)
class ReferencePoint:
    """One 50 Hz sample of a reference.

    ``q_body`` is the full 29-joint reference (the paper's q_t is its upper-body part, indices 12..28; the leg
    entries are the planner's whole-body hint). ``T_pelvis_palm`` is ee_t, the palm pose in the pelvis frame.
    ``T_heading_pelvis`` is where the plan expects the pelvis (heading frame of the plan's start).
    """

    q_body: np.ndarray  # (29,)
    dq_body: np.ndarray  # (29,)
    base_height: float  # h_t, pelvis height above the floor (m)
    T_pelvis_palm: dict[Hand, np.ndarray]  # ee_t per hand, 4×4
    T_heading_pelvis: np.ndarray  # 4×4

    @property
    def q_upper(self) -> np.ndarray:
        return self.q_body[12:]


@dataclass(frozen=True)
class ReferenceTrajectory:
    """A reference sampled every ``dt`` seconds; indexing past the end holds the last sample."""

    dt: float
    q_body: np.ndarray  # (T, 29)
    dq_body: np.ndarray  # (T, 29)
    base_height: np.ndarray  # (T,)
    T_pelvis_palm: dict[Hand, np.ndarray]  # per hand (T, 4, 4)
    T_heading_pelvis: np.ndarray  # (T, 4, 4)
    hand: Hand  # the active hand

    def __post_init__(self) -> None:
        n = self.q_body.shape[0]
        if n < 1:
            raise ValueError("a reference needs at least one sample")
        if self.q_body.shape != (n, 29) or self.dq_body.shape != (n, 29):
            raise ValueError("q_body and dq_body must have shape (T, 29)")
        if self.base_height.shape != (n,) or self.T_heading_pelvis.shape != (n, 4, 4):
            raise ValueError("base_height must be (T,) and T_heading_pelvis (T, 4, 4)")
        for h, T in self.T_pelvis_palm.items():
            if T.shape != (n, 4, 4):
                raise ValueError(f"T_pelvis_palm[{h.value}] must have shape (T, 4, 4)")

    def __len__(self) -> int:
        return self.q_body.shape[0]

    @property
    def duration(self) -> float:
        return (len(self) - 1) * self.dt

    def at(self, i: int) -> ReferencePoint:
        """Sample ``i`` (clamped to [0, T−1]; past the end the velocity is zero)."""
        past_end = i >= len(self)
        j = int(np.clip(i, 0, len(self) - 1))
        return ReferencePoint(
            q_body=self.q_body[j],
            dq_body=np.zeros(29) if past_end else self.dq_body[j],
            base_height=float(self.base_height[j]),
            T_pelvis_palm={h: T[j] for h, T in self.T_pelvis_palm.items()},
            T_heading_pelvis=self.T_heading_pelvis[j],
        )
