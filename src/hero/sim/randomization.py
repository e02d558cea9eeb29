"""Domain randomisation for training the learned tracker (paper appendix "Sim2Real Domain Randomization").

The paper randomises the links' centre of mass and the control delay, and calls randomising the end-effector
mass essential (without it the policy's hands oscillate); friction and pushes complete the authors' list
(``hero_isaacsim/config_values/randomization.py``). :func:`sample_randomization` draws one episode's values;
the drawn :class:`Randomization` is a scene-builder hook (``SceneConfig.builders``) that edits the robot's bodies
and contact geoms on the MjSpec, and names the plant's control delay and push.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from hero.errors import InvalidInputError
from hero.robot import g1
from hero.robot.g1 import Hand
from hero.sim.plant import PushConfig


def _range(name: str, r: tuple[float, float], lo: float, hi: float) -> None:
    if len(r) != 2 or not (np.isfinite(r[0]) and np.isfinite(r[1]) and lo <= r[0] <= r[1] <= hi):
        raise InvalidInputError(f"{name} must be a range (low, high) within [{lo}, {hi}], got {r}")


@dataclass(frozen=True)
class RandomizationConfig:
    """Ranges of the per-episode randomisation (SI units)."""

    # m, ± per axis on the pelvis's centre of mass (randomization.py: base CoM x ±0.025, y ±0.05, z ±0.05)
    base_com_offset: tuple[float, float, float] = (0.025, 0.05, 0.05)
    # m, ± per axis on every other body link's centre of mass (ours: the paper says "link CoM" without a range)
    link_com_offset: float = 0.01
    # palm (end-effector) mass: m·U(scale) + U(added) kg (randomization.py: ×U(0.5, 3) + U(0, 1.5) kg); the palm
    # is the wrist_yaw link, which carries the Dex-3 palm in the model; its inertia scales with its mass
    ee_mass_scale: tuple[float, float] = (0.5, 3.0)
    ee_added_mass: tuple[float, float] = (0.0, 1.5)  # kg
    # sliding friction of the feet and the floor (randomization.py: U(0.25, 1.25))
    friction: tuple[float, float] = (0.25, 1.25)
    # control steps between a command and the motors (paper appendix: control delay; 0–2 as the plant allows)
    control_delay_steps: tuple[int, int] = (0, 2)
    # one horizontal push on the pelvis per episode with this probability (ours: the authors push by velocity
    # every 1–3 s up to 0.5 m/s; a 0.2 s force of 80 N changes a 34 kg robot's velocity by 0.47 m/s)
    push_probability: float = 0.5
    push_force: tuple[float, float] = (20.0, 80.0)  # N
    push_duration: float = 0.2  # s
    push_start: tuple[float, float] = (1.0, 12.0)  # s of simulated time

    def __post_init__(self) -> None:
        if len(self.base_com_offset) != 3 or not all(0 <= v <= 0.1 for v in self.base_com_offset):
            raise InvalidInputError(f"base CoM offsets must be three values in [0, 0.1] m, got {self.base_com_offset}")
        if not 0 <= self.link_com_offset <= 0.05:
            raise InvalidInputError(f"link CoM offset must lie in [0, 0.05] m, got {self.link_com_offset}")
        _range("ee_mass_scale", self.ee_mass_scale, 0.0, 10.0)
        _range("ee_added_mass", self.ee_added_mass, 0.0, 5.0)
        _range("friction", self.friction, 0.05, 3.0)
        lo, hi = self.control_delay_steps
        if not (isinstance(lo, int) and isinstance(hi, int) and 0 <= lo <= hi <= 2):
            raise InvalidInputError(
                f"control delay must be a range of whole steps within [0, 2], got {self.control_delay_steps}"
            )
        if not 0 <= self.push_probability <= 1:
            raise InvalidInputError(f"push probability must lie in [0, 1], got {self.push_probability}")
        _range("push_force", self.push_force, 0.0, 500.0)
        _range("push_start", self.push_start, 0.0, 600.0)
        if not 0 < self.push_duration <= 2.0:
            raise InvalidInputError(f"push duration must lie in (0, 2] s, got {self.push_duration}")

    @classmethod
    def nominal(cls) -> RandomizationConfig:
        """No randomisation: the nominal robot, no delay, no push."""
        return cls(
            base_com_offset=(0.0, 0.0, 0.0),
            link_com_offset=0.0,
            ee_mass_scale=(1.0, 1.0),
            ee_added_mass=(0.0, 0.0),
            friction=(1.0, 1.0),
            control_delay_steps=(0, 0),
            push_probability=0.0,
        )


@dataclass(frozen=True)
class Randomization:
    """One episode's drawn values; call it on an MjSpec (a ``SceneConfig.builders`` hook)."""

    com_offsets: tuple[tuple[str, tuple[float, float, float]], ...]  # (body, Δ CoM in the body frame, m)
    palm_mass: tuple[tuple[str, float], ...]  # (body, new mass, kg)
    friction: float
    control_delay_steps: int
    push: PushConfig | None

    def __call__(self, spec: mujoco.MjSpec) -> None:
        for name, d in self.com_offsets:
            body = spec.body(name)
            body.ipos = np.asarray(body.ipos) + np.asarray(d)
        for name, mass in self.palm_mass:
            body = spec.body(name)
            ratio = mass / float(body.mass)
            body.mass = mass
            body.inertia = np.asarray(body.inertia) * ratio
            full = np.asarray(body.fullinertia, dtype=float)
            if np.all(np.isfinite(full)):
                body.fullinertia = full * ratio
        for hand in Hand:
            _set_friction(spec.geom(f"{hand.value}_foot_box"), self.friction)
        floor = spec.geom("floor")
        if floor is not None:
            _set_friction(floor, self.friction)

    def summary(self) -> dict[str, object]:
        """The drawn values, for logs."""
        return {
            "palm_mass_kg": dict(self.palm_mass),
            "friction": self.friction,
            "control_delay_steps": self.control_delay_steps,
            "push": None
            if self.push is None
            else {"force_n": list(self.push.force), "start_s": self.push.start, "duration_s": self.push.duration},
            "com_offset_m": {k: list(v) for k, v in self.com_offsets},
        }


def _set_friction(geom, mu: float) -> None:
    f = np.array(geom.friction, dtype=float)
    f[0] = mu
    geom.friction = f


def robot_bodies(spec: mujoco.MjSpec) -> list[str]:
    """The robot's link names (every body below the pelvis, the pelvis included)."""
    pelvis = spec.body(g1.PELVIS_BODY)
    out: list[str] = []

    def walk(b) -> None:
        out.append(b.name)
        for child in b.bodies:
            walk(child)

    walk(pelvis)
    return out


def sample_randomization(
    cfg: RandomizationConfig, rng: np.random.Generator, bodies: list[str], palm_masses: dict[str, float]
) -> Randomization:
    """Draw one episode's values. ``bodies`` are the robot's links (:func:`robot_bodies`), ``palm_masses`` the
    nominal mass of each palm link."""
    offsets = []
    for name in bodies:
        half = np.asarray(cfg.base_com_offset) if name == g1.PELVIS_BODY else np.full(3, cfg.link_com_offset)
        offsets.append((name, tuple(float(v) for v in rng.uniform(-half, half))))
    palms = tuple(
        (name, float(m * rng.uniform(*cfg.ee_mass_scale) + rng.uniform(*cfg.ee_added_mass)))
        for name, m in palm_masses.items()
    )
    friction = float(rng.uniform(*cfg.friction))
    delay = int(rng.integers(cfg.control_delay_steps[0], cfg.control_delay_steps[1] + 1))
    push = None
    if rng.random() < cfg.push_probability:
        angle = rng.uniform(-np.pi, np.pi)
        f = rng.uniform(*cfg.push_force)
        push = PushConfig(
            force=(float(f * np.cos(angle)), float(f * np.sin(angle)), 0.0),
            start=float(rng.uniform(*cfg.push_start)),
            duration=cfg.push_duration,
        )
    return Randomization(
        com_offsets=tuple(offsets), palm_mass=palms, friction=friction, control_delay_steps=delay, push=push
    )


def palm_bodies() -> list[str]:
    """The palm (end-effector) links whose mass is randomised: the wrist_yaw links, which carry the palm."""
    return [g1.WRIST_YAW_BODY[h] for h in Hand]
