"""What the simulator knows and a robot does not, behind one audited interface.

The plant's free-joint pose and velocity, body and site poses, the compiled model (with a twin's hidden
deviations), contacts, the rendered segmentation and the scene's objects are all reached through
:class:`PrivilegedState` (``plant.privileged``). Its readers are judging code (``hero.tasks.judging``, the
benchmarks), teachers during training (``hero.train``), explicitly named oracle options
(``hero.estimation.oracle``, ``hero.perception.oracle``) and the simulator's own parts (``hero.sim``) — never a
controller, an estimator, perception or a task. :func:`audit` records every read with the module that made it, so
a test can show that a command's defaults keep to that rule.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from hero.errors import InvalidInputError
from hero.geometry import make_pose
from hero.robot.g1 import Hand

if TYPE_CHECKING:
    from hero.robot.model import RobotModel
    from hero.sim.plant import Plant

# Modules (prefixes) that may read privileged state; everything else is robot-side.
ALLOWED_READERS: tuple[str, ...] = (
    "hero.sim",
    "hero.tasks.judging",
    "hero.bench",
    "hero.train",
    "hero.estimation.oracle",
    "hero.perception.oracle",
    "hero.deploy.sim_server",
    "hero.deploy.sim_camera",
    "hero.deploy.faults",
    "hero.deploy.viewer",
)
# The robot side: code that runs on a robot as well and must never read the simulator's truth.
ROBOT_SIDE: tuple[str, ...] = (
    "hero.robot",
    "hero.kinematics",
    "hero.planning",
    "hero.estimation",
    "hero.control",
    "hero.perception",
    "hero.tasks",
)

_audit_log: list[tuple[str, str]] | None = None


@contextmanager
def audit() -> Iterator[list[tuple[str, str]]]:
    """Record (reader module, what was read) for every privileged read made inside the block."""
    global _audit_log
    outer, _audit_log = _audit_log, []
    try:
        yield _audit_log
    finally:
        _audit_log = outer


def record_read(what: str, depth: int = 2) -> None:
    """Note a privileged read by the module ``depth`` frames up the stack (1 = the caller of this function)."""
    if _audit_log is not None:
        _audit_log.append((sys._getframe(depth).f_globals.get("__name__", "?"), what))


def is_allowed_reader(module: str) -> bool:
    return any(module == p or module.startswith(p + ".") for p in ALLOWED_READERS)


class PrivilegedState:
    """The simulator's truth about one plant (see the module docstring). Poses are 4×4 in the world frame."""

    def __init__(self, plant: Plant):
        self._plant = plant

    # ------------------------------------------------------------------ raw simulator state
    @property
    def model(self) -> mujoco.MjModel:
        """The compiled scene, a twin's hidden geometry and inertia included."""
        record_read("model")
        return self._plant._model

    @property
    def data(self) -> mujoco.MjData:
        record_read("data")
        return self._plant._data

    @property
    def robot(self) -> RobotModel:
        """Index maps into the scene model (``model``); robot-side code loads the nominal model instead."""
        record_read("robot")
        return self._plant._robot

    @property
    def twin(self):
        """The digital twin's hidden deviations (``hero.sim.twin.DigitalTwin``) or None on the nominal robot."""
        record_read("twin")
        return self._plant.cfg.twin

    def qpos(self) -> np.ndarray:
        record_read("qpos")
        return self._plant._data.qpos.copy()

    def body_joints(self) -> np.ndarray:
        """The 29 true joint angles (a twin's encoders read them with offsets and elastic deflection)."""
        record_read("body_joints")
        p = self._plant
        return p._data.qpos[p._robot.body.qpos].copy()

    # ------------------------------------------------------------------ poses
    def pelvis_pose(self) -> np.ndarray:
        """T_world_pelvis."""
        record_read("pelvis_pose")
        return self._body_pose(self._plant._robot.pelvis_body)

    def pelvis_velocity(self) -> np.ndarray:
        """(6,) linear (world) and angular (pelvis frame) velocity of the free joint."""
        record_read("pelvis_velocity")
        p = self._plant
        return p._data.qvel[p._robot.free_dof : p._robot.free_dof + 6].copy()

    def palm_pose(self, hand: Hand) -> np.ndarray:
        """T_world_palm."""
        record_read("palm_pose")
        return self._site_pose(self._plant._robot.palm_site[hand])

    def sole_pose(self, hand: Hand) -> np.ndarray:
        record_read("sole_pose")
        return self._site_pose(self._plant._robot.sole_site[hand])

    def site_pose(self, site_id: int) -> np.ndarray:
        record_read("site_pose")
        return self._site_pose(site_id)

    def body_pose(self, body: int | str) -> np.ndarray:
        record_read("body_pose")
        return self._body_pose(self._body_id(body))

    def heading_frame(self) -> np.ndarray:
        """T_world_heading now: on the floor midway between the true ankles, x along the pelvis heading."""
        record_read("heading_frame")
        p = self._plant
        d, r = p._data, p._robot
        ankles = np.array([d.xpos[r.foot_body[h]] for h in Hand])
        R = d.xmat[r.pelvis_body].reshape(3, 3)
        yaw = np.arctan2(R[1, 0], R[0, 0])
        c, s = np.cos(yaw), np.sin(yaw)
        return make_pose(
            np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]), [ankles[:, 0].mean(), ankles[:, 1].mean(), 0.0]
        )

    def max_velocity_ratio(self) -> float:
        """The largest |q̇| / velocity limit over the body joints since reset."""
        record_read("max_velocity_ratio")
        return self._plant._max_velocity_ratio

    # ------------------------------------------------------------------ events
    def fell(self) -> bool:
        """Pelvis below 0.30 m or tilted by more than ~53° (the authors' sim2sim/bench terminations.py 'fall';
        their termination.py: |g_xy| > 0.8)."""
        record_read("fell")
        p = self._plant
        z = p._data.xpos[p._robot.pelvis_body][2]
        R = p._data.xmat[p._robot.pelvis_body].reshape(3, 3)
        return bool(z < 0.30 or np.hypot(R[2, 0], R[2, 1]) > 0.8)

    def touching(self, body: int | str, others: np.ndarray) -> bool:
        """Whether body ``body`` is in contact with any of the bodies ``others`` now."""
        record_read("touching")
        b = self._body_id(body)
        d, m = self._plant._data, self._plant._model
        geoms = d.contact.geom[: d.ncon]
        if not len(geoms):
            return False
        bodies = m.geom_bodyid[geoms]
        other = np.where(bodies[:, 0] == b, bodies[:, 1], np.where(bodies[:, 1] == b, bodies[:, 0], -1))
        return bool(np.isin(other, others).any())

    def body_id(self, name: str) -> int:
        record_read("body_id")
        return self._body_id(name)

    # ------------------------------------------------------------------ internals (no audit: called above)
    def _body_id(self, body: int | str) -> int:
        if isinstance(body, (int, np.integer)):
            return int(body)
        try:
            return int(self._plant._model.body(body).id)
        except KeyError:
            raise InvalidInputError(f"the scene has no body {body!r}") from None

    def _body_pose(self, b: int) -> np.ndarray:
        d = self._plant._data
        return make_pose(d.xmat[b].reshape(3, 3).copy(), d.xpos[b].copy())

    def _site_pose(self, s: int) -> np.ndarray:
        d = self._plant._data
        return make_pose(d.site_xmat[s].reshape(3, 3).copy(), d.site_xpos[s].copy())
