"""The digital twin: a "real" G1 in simulation whose geometry and compliance differ from the nominal model.

The paper's central finding (§3.2, Table 6) is that the G1's analytical FK and leg odometry are wrong by
centimetres. Without a real robot we make that gap reproducible: a :class:`DigitalTwin` samples hidden,
seeded deviations — joint encoder offsets, link-length and joint-axis errors, joint elasticity (the link
lags the motor by τ/k under gravity load), mass and centre-of-mass errors, the head camera's mount pitch —
and the plant applies them (``PlantConfig.twin``): geometry and inertia when the MjSpec is built, the
encoder offsets and elastic deflection where the motors' PD and the encoders meet the joints.

Controllers and estimators see only encoders and IMU; the sampled values stay inside this object and are
read only by judges (``DigitalTwin.hidden``), e.g. the camera-calibration error against the true mount.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field

import mujoco
import numpy as np

from hero.errors import InvalidInputError
from hero.robot import g1

# Named "robots": each is the default deviation profile drawn with its own seed.
TWIN_ROBOTS: dict[str, int] = {"twin-a": 11, "twin-b": 22, "twin-c": 33}
NOMINAL = "nominal"  # the twin with no deviations at all (a reference: what the simulation alone gets wrong)
DEFAULT_TWIN = "twin-a"

_WRIST = ("wrist_roll", "wrist_pitch", "wrist_yaw")


def joint_group(name: str) -> str:
    """'leg', 'waist', 'wrist' or 'arm' for one of the 29 body joints."""
    if name in g1.WAIST_JOINTS:
        return "waist"
    if any(k in name for k in ("hip", "knee", "ankle")):
        return "leg"
    if any(k in name for k in _WRIST):
        return "wrist"
    return "arm"


@dataclass(frozen=True)
class TwinProfile:
    """How large the hidden deviations are (standard deviations unless said otherwise; SI units).

    The defaults are our modelling choice, tuned so that on the collected data analytical FK is off by
    about 1.3 cm / 6° at the palm and analytical leg odometry by about 1.0 cm / 0.5° (paper Table 6, row
    "Analytical FK"); ``hero bench fk`` reports what a profile actually produces.
    """

    encoder_offset: dict[str, float] = field(
        default_factory=lambda: {
            "leg": np.deg2rad(0.3),
            "waist": np.deg2rad(0.5),
            "arm": np.deg2rad(0.5),
            "wrist": np.deg2rad(3.0),
        }
    )
    # m per axis, on the body each joint moves. None on the legs: our model-based balance controller does
    # not survive mismatched leg lengths (3 mm per axis on the legs, stiffer legs: 21 falls in 10 simulated
    # minutes of `hero collect`, docs/decisions.md); the legs get encoder, axis and elastic errors.
    link_offset: dict[str, float] = field(
        default_factory=lambda: {"leg": 0.0, "waist": 0.001, "arm": 0.001, "wrist": 0.001}
    )
    palm_offset: float = 0.0015  # m per axis, the true palm point against the nominal one
    axis_tilt: float = np.deg2rad(0.3)  # rad, tilt of each hinge axis
    # Series elasticity: stiffness k = ratio · kp of the joint's motor; the link lags the motor by τ/k.
    stiffness_ratio: dict[str, float] = field(
        default_factory=lambda: {"leg": 16.0, "waist": 60.0, "arm": 60.0, "wrist": 40.0}
    )
    mass_scale: float = 0.08  # each link's mass × U(1 − a, 1 + a)
    com_offset: float = 0.005  # m per axis, each link's centre of mass
    camera_pitch: tuple[float, float] = (np.deg2rad(2.0), np.deg2rad(6.0))  # U(lo, hi): passive neck pitch

    def __post_init__(self) -> None:
        groups = {"leg", "waist", "arm", "wrist"}
        for name in ("encoder_offset", "stiffness_ratio", "link_offset"):
            d = getattr(self, name)
            if set(d) != groups:
                raise InvalidInputError(f"{name} needs exactly the groups {sorted(groups)}, got {sorted(d)}")
            if not all(np.isfinite(v) and v >= 0 for v in d.values()):
                raise InvalidInputError(f"{name} values must be finite and ≥ 0, got {d}")
        if any(v < 1.0 for v in self.stiffness_ratio.values() if v > 0):
            raise InvalidInputError("stiffness ratios k/kp must be ≥ 1 (or 0 for rigid joints)")
        for name in ("palm_offset", "axis_tilt", "com_offset"):
            v = getattr(self, name)
            if not (np.isfinite(v) and 0 <= v <= 0.1):
                raise InvalidInputError(f"{name} must lie in [0, 0.1], got {v}")
        if not 0 <= self.mass_scale < 0.5:
            raise InvalidInputError(f"mass_scale must lie in [0, 0.5), got {self.mass_scale}")
        lo, hi = self.camera_pitch
        if not -0.5 <= lo <= hi <= 0.5:
            raise InvalidInputError(
                f"camera pitch range must satisfy −0.5 ≤ lo ≤ hi ≤ 0.5 rad, got {self.camera_pitch}"
            )

    @classmethod
    def nominal(cls) -> TwinProfile:
        """No deviations at all: the twin equals the nominal model (for tests)."""
        zero = {"leg": 0.0, "waist": 0.0, "arm": 0.0, "wrist": 0.0}
        return cls(
            encoder_offset=dict(zero),
            link_offset=dict(zero),
            palm_offset=0.0,
            axis_tilt=0.0,
            stiffness_ratio=dict(zero),
            mass_scale=0.0,
            com_offset=0.0,
            camera_pitch=(0.0, 0.0),
        )


@dataclass(frozen=True)
class TwinParameters:
    """One sampled robot: the hidden truth (never shown to a controller or estimator)."""

    encoder_offset: np.ndarray  # (29,) rad, encoder = link + offset (+ τ/k)
    stiffness: np.ndarray  # (29,) N·m/rad, 0 = rigid
    body_offset: dict[str, np.ndarray]  # body name → added position in its parent (m)
    axis_rotation: dict[str, np.ndarray]  # joint name → 3×3 rotation applied to the nominal axis
    palm_offset: dict[str, np.ndarray]  # palm site name → added position in the wrist_yaw link (m)
    mass_scale: dict[str, float]
    com_offset: dict[str, np.ndarray]
    camera_pitch: float  # rad, the head camera's true extra pitch about its mount's y axis


def _small_rotation(rng: np.random.Generator, sigma: float) -> np.ndarray:
    v = rng.normal(0.0, sigma, 3)
    R = np.empty(9)
    quat = np.empty(4)
    mujoco.mju_axisAngle2Quat(quat, v / (np.linalg.norm(v) or 1.0), float(np.linalg.norm(v)))
    mujoco.mju_quat2Mat(R, quat)
    return R.reshape(3, 3)


def resolve_seed(robot: str | int) -> int:
    """A named robot ('twin-a', …; 'twin' is the default one), an integer seed, or 'twin:<int>'."""
    if isinstance(robot, (int, np.integer)):
        return int(robot)
    if robot == "twin":  # the default robot
        robot = DEFAULT_TWIN
    if robot in TWIN_ROBOTS:
        return TWIN_ROBOTS[robot]
    if robot == NOMINAL:
        return 0
    if robot.startswith("twin:") and robot[5:].isdigit():
        return int(robot[5:])
    raise InvalidInputError(
        f"unknown twin robot {robot!r}; choose one of {sorted(TWIN_ROBOTS)}, {NOMINAL!r} or 'twin:<seed>'"
    )


class DigitalTwin:
    """Samples a robot from a profile and a seed and applies it to a plant (``PlantConfig.twin``)."""

    def __init__(self, robot: str | int = DEFAULT_TWIN, profile: TwinProfile | None = None):
        self.robot = robot if isinstance(robot, str) else f"twin:{robot}"
        self.seed = resolve_seed(robot)
        self.profile = profile or (TwinProfile.nominal() if robot == NOMINAL else TwinProfile())
        self._params = self._sample(np.random.default_rng(self.seed))

    # ------------------------------------------------------------------ sampling
    def _sample(self, rng: np.random.Generator) -> TwinParameters:
        p = self.profile
        names = g1.BODY_JOINTS
        groups = [joint_group(n) for n in names]
        offset = np.array([rng.normal(0.0, p.encoder_offset[g]) for g in groups])
        kp = np.array([m.kp for m in g1.BODY_MOTORS])
        stiffness = np.array([p.stiffness_ratio[g] for g in groups]) * kp
        spec = _nominal_bodies()

        # Per-name sub-streams so a change in one kind of deviation leaves the others of a robot unchanged.
        def sub(tag: str) -> np.random.Generator:
            return np.random.default_rng([self.seed, zlib.crc32(tag.encode())])

        r = sub("link")
        body_offset = {b: r.normal(0.0, p.link_offset[g], 3) for b, g in zip(spec["joint_bodies"], groups)}
        r = sub("axis")
        axis_rotation = {j: _small_rotation(r, p.axis_tilt) for j in names}
        r = sub("palm")
        palm_offset = {g1.PALM_SITE[h]: r.normal(0.0, p.palm_offset, 3) for h in g1.Hand}
        r = sub("mass")
        mass_scale = {b: float(r.uniform(1 - p.mass_scale, 1 + p.mass_scale)) for b in spec["massive"]}
        com_offset = {b: r.normal(0.0, p.com_offset, 3) for b in spec["massive"]}
        camera_pitch = float(sub("camera").uniform(*p.camera_pitch))
        return TwinParameters(
            offset, stiffness, body_offset, axis_rotation, palm_offset, mass_scale, com_offset, camera_pitch
        )

    def hidden(self) -> TwinParameters:
        """The true deviations: for judges and reports only, never for a controller or an estimator."""
        return self._params

    # ------------------------------------------------------------------ plant hooks
    def modify_spec(self, spec: mujoco.MjSpec) -> None:
        """Apply the geometric and inertial deviations to a robot (or scene) spec before it is compiled."""
        prm = self._params
        for name, dp in prm.body_offset.items():
            b = spec.body(name)
            b.pos = np.asarray(b.pos) + dp
        for name, R in prm.axis_rotation.items():
            j = spec.joint(name)
            j.axis = R @ np.asarray(j.axis, dtype=float)
        for name, dp in prm.palm_offset.items():
            s = spec.site(name)
            s.pos = np.asarray(s.pos) + dp
        for name, scale in prm.mass_scale.items():
            b = spec.body(name)
            b.mass = float(b.mass) * scale
            b.inertia = np.asarray(b.inertia) * scale
            b.ipos = np.asarray(b.ipos) + prm.com_offset[name]
        for cam in spec.cameras:
            if "head" in cam.name:  # the passive neck pitch (paper appendix, Fig. 9c)
                cam.quat = _pitch_camera(np.asarray(cam.quat, dtype=float), prm.camera_pitch)

    def encoder_reading(self, q_link: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """What the encoders report: the motor side, i.e. link angle + offset + elastic deflection τ/k."""
        return q_link + self._params.encoder_offset + self._deflection(tau)

    def motor_setpoint(self, ctrl: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Setpoint of the plant's link-side PD so it acts like the motor's PD on the encoder angle:
        τ = kp(q* − θ) with θ = q + offset + τ/k, i.e. a PD on q with setpoint q* − offset − τ/k
        (τ from the previous physics step; stable since kp/k ≤ 1)."""
        return ctrl - self._params.encoder_offset - self._deflection(tau)

    def _deflection(self, tau: np.ndarray) -> np.ndarray:
        k = self._params.stiffness
        out = np.zeros_like(tau, dtype=float)
        m = k > 0
        out[m] = tau[m] / k[m]
        return out


def _pitch_camera(quat_wxyz: np.ndarray, pitch: float) -> np.ndarray:
    """The camera's orientation turned by ``pitch`` about its mount's y axis (the neck's pitch axis)."""
    dq = np.array([np.cos(pitch / 2), 0.0, np.sin(pitch / 2), 0.0])
    out = np.empty(4)
    mujoco.mju_mulQuat(out, dq, quat_wxyz / np.linalg.norm(quat_wxyz))
    return out


_BODIES_CACHE: dict[str, tuple[str, ...]] | None = None


def _nominal_bodies() -> dict[str, tuple[str, ...]]:
    """Names of the bodies the 29 body joints move, and of every robot body with mass (model-file order)."""
    global _BODIES_CACHE
    if _BODIES_CACHE is None:
        from hero.robot.model import build_robot_spec

        spec = build_robot_spec()
        joint_bodies = tuple(spec.joint(n).parent.name for n in g1.BODY_JOINTS)
        massive = tuple(b.name for b in spec.bodies if b.name != "world" and b.mass > 0)
        _BODIES_CACHE = {"joint_bodies": joint_bodies, "massive": massive}
    return _BODIES_CACHE
