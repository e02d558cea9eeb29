"""Input and output guards shared by the trackers: refuse non-finite inputs, never emit non-finite commands."""

from __future__ import annotations

import numpy as np

from hero.control.tracker import TrackerInput
from hero.errors import InvalidInputError
from hero.robot.interface import Proprioception


def _finite(name: str, value: np.ndarray, shape: tuple[int, ...] | None = None) -> None:
    v = np.asarray(value, dtype=float)
    if shape is not None and v.shape != shape:
        raise InvalidInputError(f"{name} must have shape {shape}, got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise InvalidInputError(f"{name} contains NaN or infinite values; a tracker needs finite inputs")


def check_observation(obs: Proprioception) -> None:
    """Encoders and IMU must be finite with the G1's shapes; the IMU quaternion must be non-zero."""
    _finite("obs.q", obs.q, (29,))
    _finite("obs.dq", obs.dq, (29,))
    _finite("obs.quat_imu", obs.quat_imu, (4,))
    _finite("obs.gyro", obs.gyro, (3,))
    for h, qh in obs.q_hands.items():
        _finite(f"obs.q_hands[{h.value}]", qh, (7,))
    if float(np.linalg.norm(obs.quat_imu)) < 1e-6:
        raise InvalidInputError("obs.quat_imu must be a unit quaternion (w, x, y, z), got a zero vector")


def check_tracker_input(inp: TrackerInput) -> None:
    """Every array a tracker reads must be finite and correctly shaped.

    The hot path is one shape check per array and one np.isfinite over their concatenation; the per-array
    checks run only to name the offending input."""
    ref = inp.ref
    arrays = _tracker_arrays(inp)
    try:
        ok = all(np.shape(v) == shape for _, v, shape in arrays)
        ok = ok and bool(np.isfinite(np.concatenate([np.ravel(v) for _, v, _ in arrays])).all())
    except (TypeError, ValueError):
        ok = False
    if not ok:
        for name, v, shape in arrays:
            _finite(name, v, shape)
    if float(np.linalg.norm(inp.obs.quat_imu)) < 1e-6:
        raise InvalidInputError("obs.quat_imu must be a unit quaternion (w, x, y, z), got a zero vector")
    if not 0.0 < ref.base_height < 1.5:
        raise InvalidInputError(f"ref.base_height must lie in (0, 1.5) m, got {ref.base_height}")


def _tracker_arrays(inp: TrackerInput) -> list[tuple[str, object, tuple[int, ...]]]:
    """(name, value, shape) of every array in a tracker input, observation first."""
    obs, ref = inp.obs, inp.ref
    out: list[tuple[str, object, tuple[int, ...]]] = [
        ("obs.q", obs.q, (29,)),
        ("obs.dq", obs.dq, (29,)),
        ("obs.quat_imu", obs.quat_imu, (4,)),
        ("obs.gyro", obs.gyro, (3,)),
    ]
    out += [(f"obs.q_hands[{h.value}]", v, (7,)) for h, v in obs.q_hands.items()]
    out += [
        ("ref.q_body", ref.q_body, (29,)),
        ("ref.dq_body", ref.dq_body, (29,)),
        ("ref.base_height", np.array([ref.base_height], dtype=float), (1,)),
        ("ref.T_heading_pelvis", ref.T_heading_pelvis, (4, 4)),
    ]
    out += [(f"ref.T_pelvis_palm[{h.value}]", T, (4, 4)) for h, T in ref.T_pelvis_palm.items()]
    out += [(f"delta_ee[{h.value}]", T, (4, 4)) for h, T in inp.delta_ee.items()]
    out += [("T_heading_pelvis", inp.T_heading_pelvis, (4, 4)), ("velocity_command", inp.velocity_command, (3,))]
    out += [(f"hand_closure[{h.value}]", np.array([c], dtype=float), (1,)) for h, c in inp.hand_closure.items()]
    return out


def finite_or(value: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """``value`` where finite, else ``fallback`` (keeps a numerical failure from reaching the motors)."""
    v = np.asarray(value, dtype=float)
    return np.where(np.isfinite(v), v, fallback)
