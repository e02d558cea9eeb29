"""`hero view`: a live web viewer (viser) of what the robot measures, believes and plans.

The robot is drawn from its MJCF at the joint angles the encoders report and at the base pose the loop's
odometry estimates — on a real G1 that is all there is. The viewer's fixed frame is the heading frame of the
run's start (``world`` below). Around the robot it draws the obstacles the planner was given (the table), what
perception found (the object's point cloud, the chosen grasp, the Dex-3 palm target, the camera image with
the detection), the palm target and the planned palm path. The simulator's true scene is drawn only on
request, labelled as such, and is read in one place: :func:`simulator_truth`.

Sources of robot state are callables returning a :class:`RobotState` (:data:`RobotStateSource`): a recorded
reach (:class:`ReplaySource`), any :class:`~hero.robot.interface.RobotInterface` with an odometry
(:class:`ProprioceptionSource`, e.g. a G1 over DDS whose ``read()`` decodes LowState), or the HERO loop
itself while a task runs (:class:`LoopFollower`).
"""

from __future__ import annotations

import contextlib
import io
import socket
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Self

import mujoco
import numpy as np

from hero.errors import InvalidInputError
from hero.geometry import compose, quat_from_matrix
from hero.planning.collision import table_box
from hero.robot import g1
from hero.robot.g1 import Hand
from hero.robot.model import RobotModel, build_robot_spec
from hero.sim.scene import TableConfig

if TYPE_CHECKING:
    from hero.control.loop import HeroLoop
    from hero.estimation.odometry import BaseOdometry
    from hero.robot.interface import RobotInterface

ROBOT_NODE = "/bodies"  # mjviser's parent node of the moving bodies' meshes
COLLISION_GEOM_GROUP = 3  # MuJoCo Menagerie's G1: collision geoms are group 3, visual meshes group 2
STATUS_PERIOD_S = 0.25  # the status text is refreshed at most this often (it is a GUI message of its own)
RATE_WINDOW = 100_000  # update timestamps kept for the rate statistics (over half an hour at 50 Hz)
Box = tuple[tuple[float, float, float], tuple[float, float, float]]  # (centre, half size), world frame, m

LIGHTING = ("environment", "simple")
# colours (RGB) of the overlays
PATH_COLOR = (255, 150, 0)
OBSTACLE_COLOR = (150, 120, 90)
TRUTH_COLOR = (220, 40, 220)


@dataclass(frozen=True)
class ViewerConfig:
    """Where the viewer listens and how often it sends scene updates."""

    host: str = "127.0.0.1"  # loopback only unless asked otherwise
    port: int = 8080  # viser's default; 0 lets the system choose a free port; a busy port moves to the next free one
    max_rate_hz: float = 60.0  # LoopFollower sends at most this many robot updates per second of wall time
    model_file: str | None = None  # robot MJCF (default: $HERO_G1_MODEL or Menagerie's g1_with_hands.xml)
    # "environment": image-based lighting from an HDR map (mjviser's look); "simple": two plain lights without
    # shadows, which a browser on software WebGL draws within seconds instead of tens of seconds
    lighting: str = "environment"

    def __post_init__(self) -> None:
        if self.lighting not in LIGHTING:
            raise InvalidInputError(f"viewer lighting must be one of {LIGHTING}, got {self.lighting!r}")
        if not isinstance(self.host, str) or not self.host.strip():
            raise InvalidInputError(f"viewer host must be a host name or address, got {self.host!r}")
        if not isinstance(self.port, int) or not 0 <= self.port <= 65535:
            raise InvalidInputError(f"viewer port must lie in [0, 65535] (0: any free port), got {self.port!r}")
        if not (np.isfinite(self.max_rate_hz) and 1.0 <= self.max_rate_hz <= 1000.0):
            raise InvalidInputError(f"viewer update rate must lie in [1, 1000] Hz, got {self.max_rate_hz}")


@dataclass(frozen=True)
class RobotState:
    """One robot pose to draw: the 29 body joints (BODY_JOINTS order), the fingers, the pelvis in the world."""

    time: float
    q: np.ndarray  # (29,)
    q_hands: Mapping[Hand, np.ndarray]  # (7,) per hand
    T_world_pelvis: np.ndarray  # 4×4

    def __post_init__(self) -> None:
        q = np.asarray(self.q, dtype=float)
        if q.shape != (g1.NUM_BODY_JOINTS,) or not np.all(np.isfinite(q)):
            raise InvalidInputError(f"q must be {g1.NUM_BODY_JOINTS} finite joint angles, got shape {q.shape}")
        T = np.asarray(self.T_world_pelvis, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise InvalidInputError("T_world_pelvis must be a finite 4×4 pose")
        hands = {}
        for h in Hand:
            v = np.asarray(self.q_hands.get(h, np.zeros(len(g1.HAND_JOINTS[h]))), dtype=float)
            if v.shape != (len(g1.HAND_JOINTS[h]),) or not np.all(np.isfinite(v)):
                raise InvalidInputError(f"q_hands[{h.value}] must be {len(g1.HAND_JOINTS[h])} finite angles")
            hands[h] = v
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "T_world_pelvis", T)
        object.__setattr__(self, "q_hands", hands)


RobotStateSource = Callable[[], "RobotState | None"]  # None: nothing new since the last call


def check_bindable(host: str) -> None:
    """Raise InvalidInputError unless this computer can listen on ``host`` (viser would retry a host it cannot
    bind on a thousand ports and never return)."""
    try:
        infos = socket.getaddrinfo(host, 0, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except socket.gaierror as exc:
        raise InvalidInputError(f"viewer host {host!r} is not a known address or host name ({exc.strerror})") from exc
    family, kind, proto, _, address = infos[0]
    with socket.socket(family, kind, proto) as sock:
        try:
            sock.bind(address)
        except OSError as exc:
            raise InvalidInputError(
                f"the viewer cannot listen on {host!r}: {exc.strerror}; use 127.0.0.1 (this "
                f"computer only), 0.0.0.0 (every network) or one of this computer's "
                f"addresses"
            ) from exc


def visual_robot_model(model_file: str | None = None) -> mujoco.MjModel:
    """The robot MJCF without its collision geoms: the same bodies and joints, only what is drawn."""
    spec = build_robot_spec(model_file)
    for geom in list(spec.geoms):
        if geom.group >= COLLISION_GEOM_GROUP:
            spec.delete(geom)
    return spec.compile()


class Viewer:
    """A viser server with the robot and HERO's overlays. Every ``show_*`` adds a node or replaces the one of
    the same name; names are scene paths (``/plan/palm_path``). Poses are in the viewer's world frame."""

    def __init__(self, config: ViewerConfig | None = None):
        import mjviser
        import viser

        self.cfg = config or ViewerConfig()
        model = visual_robot_model(self.cfg.model_file)
        self._robot = RobotModel(model)
        self._data = mujoco.MjData(model)
        check_bindable(self.cfg.host)
        with contextlib.redirect_stdout(io.StringIO()):  # viser's banner; the CLI prints the URL itself
            self.server = viser.ViserServer(host=self.cfg.host, port=self.cfg.port, verbose=False)
        self._lock = threading.RLock()
        self._handles: dict[str, Any] = {}
        self._update_times: deque[float] = deque(maxlen=RATE_WINDOW)  # wall clock at the start of each update
        self._updates = 0
        self._status_at, self._status_count = -np.inf, 0
        self._status_lines: dict[str, str] = {}
        self.server.initial_camera.position = (-0.9, -1.9, 1.7)
        self.server.initial_camera.look_at = (0.35, 0.0, 0.8)
        self.server.initial_camera.up = (0.0, 0.0, 1.0)
        self.server.scene.set_up_direction("+z")
        self.server.scene.add_grid("/floor", width=6.0, height=6.0, cell_size=0.25, plane_opacity=0.25)
        self._robot_root = self.server.scene.add_frame(ROBOT_NODE, show_axes=False)
        self._scene = mjviser.ViserMujocoScene(self.server, model, num_envs=1)
        self._scene.camera_tracking_enabled = False  # the world frame stays put; overlays are drawn in it
        for handle in self._scene.site_handles_by_group.values():
            handle.visible = False
        if self.cfg.lighting == "simple":
            self.server.scene.configure_environment_map(hdri=None)
            self.server.scene.configure_default_lights(enabled=True, cast_shadow=False)
            self.server.scene.add_light_hemisphere("/lights/sky", ground_color=(120, 110, 100), intensity=2.5)
        self._robot_nodes = tuple(group.handle.name for group in self._scene._mesh_groups)
        self._update_message = _scene_update_message()
        self._fast_updates = self._update_message is not None and all(
            group.mocap_ids is None and hasattr(group.handle, "_impl") for group in self._scene._mesh_groups
        )
        self._status = self.server.gui.add_markdown("**HERO** — waiting for the robot")
        self._image = None
        self.update_robot(g1.default_body_pose(), {}, self._standing_pelvis())

    # ------------------------------------------------------------------ server
    @property
    def url(self) -> str:
        host = self.server.get_host()
        shown = "127.0.0.1" if host in ("0.0.0.0", "") else host
        return f"http://{shown}:{self.server.get_port()}"

    @property
    def port(self) -> int:
        return int(self.server.get_port())

    def client_count(self) -> int:
        return len(self.server.get_clients())

    def wait_for_client(self, timeout: float = 30.0) -> bool:
        """Whether a browser connected within ``timeout`` seconds."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.client_count():
                return True
            time.sleep(0.05)
        return bool(self.client_count())

    def close(self) -> None:
        with contextlib.redirect_stdout(io.StringIO()):  # "(viser) Server stopped"
            self.server.stop()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------------ robot
    @property
    def robot_nodes(self) -> tuple[str, ...]:
        """Scene names of the robot's meshes (one per moving body and visual group)."""
        return self._robot_nodes

    def _standing_pelvis(self) -> np.ndarray:
        qpos = self._robot.standing_qpos()
        T = np.eye(4)
        T[:3, 3] = qpos[self._robot.free_qpos : self._robot.free_qpos + 3]
        return T

    def update_robot(
        self, q: np.ndarray, q_hands: Mapping[Hand, np.ndarray], T_world_pelvis: np.ndarray, time_s: float | None = None
    ) -> None:
        """Pose the robot: body joints, fingers (missing hands stay open) and the pelvis in the world."""
        self.update(
            RobotState(time=np.nan if time_s is None else time_s, q=q, q_hands=q_hands, T_world_pelvis=T_world_pelvis)
        )

    def update(self, state: RobotState) -> None:
        r, d = self._robot, self._data
        with self._lock:
            now = time.perf_counter()
            self._update_times.append(now)
            self._updates += 1
            d.qpos[r.free_qpos : r.free_qpos + 3] = state.T_world_pelvis[:3, 3]
            d.qpos[r.free_qpos + 3 : r.free_qpos + 7] = quat_from_matrix(state.T_world_pelvis[:3, :3])
            d.qpos[r.body.qpos] = state.q
            for h in Hand:
                d.qpos[r.hands[h].qpos] = state.q_hands[h]
            mujoco.mj_kinematics(r.model, d)
            if self._fast_updates:
                self._send_body_poses()
            else:
                self._scene.update_from_mjdata(d)
            if np.isfinite(state.time):
                self._status_lines["time"] = f"t = {state.time:.2f} s"
            if now - self._status_at >= STATUS_PERIOD_S:
                self._refresh_status(now)

    def _send_body_poses(self) -> None:
        """The moving bodies' poses, one scene message per mesh group with both its positions and orientations.

        mjviser's update sets the two properties through viser's handle setters, two messages and their
        per-property checks per group (3.2 ms per robot update against 0.85 ms here, median on the 2-core CI
        machine); the messages and the handles' stored properties are the same either way."""
        d = self._data
        with self.server.atomic():
            for group in self._scene._mesh_groups:
                pos = d.xpos[group.body_ids].astype(np.float32)
                wxyz = d.xquat[group.body_ids].astype(np.float32)
                impl = group.handle._impl
                if np.array_equal(impl.props.batched_positions, pos) and np.array_equal(impl.props.batched_wxyzs, wxyz):
                    continue
                impl.props.batched_positions, impl.props.batched_wxyzs = pos, wxyz
                impl.api._queue_scene_message(
                    self._update_message(impl.name, {"batched_positions": pos, "batched_wxyzs": wxyz})
                )
        self.server.flush()

    def drawn_body_pose(self, body: str) -> tuple[np.ndarray, np.ndarray]:
        """(position, quaternion w, x, y, z) at which the viewer last sent a robot body's meshes, world frame."""
        body_id = self._robot.model.body(body).id
        for group in self._scene._mesh_groups:
            hit = np.flatnonzero(group.body_ids == body_id)
            if hit.size:
                return (
                    np.asarray(group.handle.batched_positions[hit[0]], float),
                    np.asarray(group.handle.batched_wxyzs[hit[0]], float),
                )
        raise InvalidInputError(f"the viewer draws no meshes for body {body!r}")

    def set_robot_visible(self, visible: bool) -> None:
        self._robot_root.visible = bool(visible)

    def ready(self) -> bool:
        """Whether a robot update now would stay within ``max_rate_hz`` (measured from the last one's start)."""
        if not self._update_times:
            return True
        return time.perf_counter() - self._update_times[-1] >= 1.0 / self.cfg.max_rate_hz

    @property
    def update_count(self) -> int:
        """Robot updates sent since the viewer started."""
        return self._updates

    def update_rate(self, since: int = 0) -> dict[str, float]:
        """Robot updates per second of wall time from update number ``since`` on: the median and the 10th
        percentile of 1 / interval, and the mean (updates over elapsed time)."""
        first_kept = self._updates - len(self._update_times)
        t = np.array(self._update_times)[max(0, since - first_kept) :]
        if len(t) < 3:
            return {
                "updates": float(len(t)),
                "median_hz": float("nan"),
                "p10_hz": float("nan"),
                "mean_hz": float("nan"),
            }
        dt = np.diff(t)
        return {
            "updates": float(len(t)),
            "median_hz": float(1.0 / np.median(dt)),
            "p10_hz": float(1.0 / np.percentile(dt, 90)),
            "mean_hz": float(len(dt) / (t[-1] - t[0])),
        }

    # ------------------------------------------------------------------ overlays
    def set_status(self, key: str, text: str) -> None:
        """One line of the status panel (e.g. the phase); lines keep the order they were first set in."""
        with self._lock:
            self._status_lines[key] = text
            self._refresh_status(time.perf_counter())

    def _refresh_status(self, now: float) -> None:
        """The status panel: its lines and the robot updates per second since the last refresh."""
        lines = list(self._status_lines.values())
        if np.isfinite(self._status_at) and now > self._status_at and self._updates > self._status_count:
            lines.append(f"{(self._updates - self._status_count) / (now - self._status_at):.0f} robot updates/s")
        self._status_at, self._status_count = now, self._updates
        self._status.content = "**HERO**  \n" + "  \n".join(lines)

    def _replace(self, name: str, handle: Any) -> Any:
        self._handles[name] = handle  # viser replaced a node of the same name itself
        return handle

    def has_node(self, name: str) -> bool:
        return name in self._handles or name in self._robot_nodes

    def remove(self, name: str) -> None:
        """Remove an overlay and the overlays below it (``/perception`` removes ``/perception/cloud``)."""
        prefix = name.rstrip("/") + "/"
        with self._lock:
            doomed = {k for k in self._handles if k == name or k.startswith(prefix)}
            for key in sorted(doomed):
                handle = self._handles.pop(key)
                if not any(key.startswith(other + "/") for other in doomed):  # viser removes the children itself
                    handle.remove()

    def show_frame(
        self, name: str, T_world_frame: np.ndarray, axes_length: float = 0.08, label: str | None = None
    ) -> None:
        """Axes at a pose (x red, y green, z blue), optionally with a text label."""
        T = _check_pose(T_world_frame, name)
        wxyz, pos = quat_from_matrix(T[:3, :3]), T[:3, 3]
        with self._lock:
            handle = self._handles.get(name)
            if handle is None:
                handle = self._replace(
                    name,
                    self.server.scene.add_frame(
                        name, axes_length=axes_length, axes_radius=axes_length / 20, wxyz=wxyz, position=pos
                    ),
                )
            else:
                handle.wxyz, handle.position = wxyz, pos
            if label is not None and f"{name}/label" not in self._handles:
                self._replace(
                    f"{name}/label",
                    self.server.scene.add_label(
                        f"{name}/label", label, position=(0.0, 0.0, 0.02), font_screen_scale=0.7
                    ),
                )

    def show_cloud(
        self, name: str, points_world: np.ndarray, colors: np.ndarray | tuple[int, int, int], point_size: float = 0.004
    ) -> None:
        """A point cloud (N×3, m) with per-point (N×3 uint8) or one colour; kept in float32 (metric)."""
        pts = np.asarray(points_world, dtype=np.float32).reshape(-1, 3)
        keep = np.all(np.isfinite(pts), axis=1)
        cols = np.asarray(colors, dtype=np.uint8)
        if cols.ndim == 2:
            if cols.shape != (len(pts), 3):
                raise InvalidInputError(
                    f"cloud {name}: colours must be N×3 for N = {len(pts)} points, got {cols.shape}"
                )
            cols = cols[keep]
        with self._lock:
            self._replace(
                name,
                self.server.scene.add_point_cloud(
                    name, pts[keep], cols, point_size=point_size, precision="float32", point_shape="circle"
                ),
            )

    def show_path(
        self, name: str, points_world: np.ndarray, color: tuple[int, int, int] = PATH_COLOR, thickness: float = 0.006
    ) -> None:
        """A polyline through the points (N×3, m)."""
        pts = np.asarray(points_world, dtype=float).reshape(-1, 3)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        if len(pts) < 2:
            self.remove(name)
            return
        segments = np.stack([pts[:-1], pts[1:]], axis=1)
        with self._lock:
            self._replace(name, self.server.scene.add_line_segments(name, segments, color, thickness=thickness))

    def show_boxes(
        self, name: str, boxes: Iterable[Box], color: tuple[int, int, int] = OBSTACLE_COLOR, opacity: float = 0.8
    ) -> None:
        """Boxes given as (centre, half size) in the world, e.g. the planner's obstacles."""
        with self._lock:
            self.remove(name)
            for k, (center, half) in enumerate(boxes):
                node = f"{name}/box{k}"
                self._replace(
                    node,
                    self.server.scene.add_box(
                        node,
                        color=color,
                        dimensions=tuple(2.0 * np.asarray(half, float)),
                        position=tuple(center),
                        opacity=opacity,
                        cast_shadow=False,
                        receive_shadow=False,
                    ),
                )

    def show_table(self, table: TableConfig, name: str = "/obstacles/table") -> None:
        self.show_boxes(name, [table_box(table)])

    def show_image(self, rgb: np.ndarray, label: str = "head camera") -> None:
        """The camera image (H×W×3 uint8) in the side panel."""
        img = np.asarray(rgb)
        if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
            raise InvalidInputError(f"the camera image must be H×W×3 uint8, got {img.shape} {img.dtype}")
        with self._lock:
            if self._image is None:
                self._image = self.server.gui.add_image(img, label=label, format="jpeg")
            else:
                self._image.image = img

    def show_camera(self, name: str, T_world_camera: np.ndarray, intrinsics: Any, scale: float = 0.12) -> None:
        """The camera's frustum at its (optical frame: z forward, x right, y down) pose."""
        T = _check_pose(T_world_camera, name)
        fov = 2.0 * np.arctan2(intrinsics.height / 2.0, intrinsics.fy)
        with self._lock:
            self._replace(
                name,
                self.server.scene.add_camera_frustum(
                    name,
                    fov=float(fov),
                    aspect=intrinsics.width / intrinsics.height,
                    scale=scale,
                    thickness=0.004,
                    color=(60, 60, 200),
                    wxyz=quat_from_matrix(T[:3, :3]),
                    position=T[:3, 3],
                ),
            )

    # ------------------------------------------------------------------ following a source
    def follow(
        self,
        source: RobotStateSource,
        rate_hz: float = 50.0,
        stop: threading.Event | None = None,
        duration: float | None = None,
    ) -> int:
        """Poll ``source`` at ``rate_hz`` and draw each new state until ``stop`` is set or ``duration`` seconds
        have passed; returns the number of states drawn."""
        if not (np.isfinite(rate_hz) and 1.0 <= rate_hz <= 1000.0):
            raise InvalidInputError(f"follow rate must lie in [1, 1000] Hz, got {rate_hz}")
        stop = stop or threading.Event()
        period, drawn = 1.0 / rate_hz, 0
        t0 = next_t = time.monotonic()
        while not stop.is_set() and (duration is None or time.monotonic() - t0 < duration):
            state = source()
            if state is not None:
                self.update(state)
                drawn += 1
            next_t += period
            stop.wait(max(0.0, next_t - time.monotonic()))
        return drawn


def _scene_update_message():
    """viser's scene-node update message class (a dict of property changes), or None where this viser has none
    (the viewer then updates through mjviser's public path)."""
    try:
        from viser._messages import SceneNodeUpdateMessage
    except ImportError:
        return None
    return SceneNodeUpdateMessage


def _check_pose(T: np.ndarray, name: str) -> np.ndarray:
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise InvalidInputError(f"{name}: the pose must be a finite 4×4 matrix")
    return T


def transform_points(T_a_b: np.ndarray, points_b: np.ndarray) -> np.ndarray:
    """Points (N×3) from frame b to frame a."""
    p = np.asarray(points_b, dtype=float).reshape(-1, 3)
    return p @ T_a_b[:3, :3].T + T_a_b[:3, 3]


class Pacer:
    """Holds a run to ``speed`` × real time: :meth:`wait` sleeps until the wall clock catches up with the
    simulated time. ``speed`` 0 does not wait (as fast as the computer goes). A run that falls more than
    ``max_lag_s`` behind (a replan, perception) is not hurried to catch up: the pacing starts afresh from there,
    so the watcher sees a pause rather than a fast-forward."""

    def __init__(self, speed: float = 1.0, max_lag_s: float = 0.1):
        if not (np.isfinite(speed) and 0.0 <= speed <= 100.0):
            raise InvalidInputError(f"viewer speed must lie in [0, 100] × real time (0: unpaced), got {speed}")
        if not (np.isfinite(max_lag_s) and max_lag_s >= 0.0):
            raise InvalidInputError(f"the pacer's lag allowance must be a non-negative time, got {max_lag_s}")
        self.speed, self.max_lag_s = float(speed), float(max_lag_s)
        self._origin: tuple[float, float] | None = None

    def wait(self, sim_time: float) -> None:
        if self.speed == 0.0 or not np.isfinite(sim_time):
            return
        now = time.perf_counter()
        if self._origin is None or sim_time < self._origin[1]:
            self._origin = (now, sim_time)
            return
        ahead = self._origin[0] + (sim_time - self._origin[1]) / self.speed - now
        if ahead > 0:
            time.sleep(ahead)
        elif ahead < -self.max_lag_s:
            self._origin = (now, sim_time)


# ---------------------------------------------------------------------- simulator truth (judging view only)
@dataclass(frozen=True)
class SimulatorTruth:
    """What only the simulator knows, for drawing next to the robot's belief: the true pelvis and palm
    poses and each object's pose (world frame)."""

    T_world_pelvis: np.ndarray
    T_world_palm: dict[Hand, np.ndarray]
    T_world_object: dict[str, np.ndarray] = field(default_factory=dict)


def simulator_truth(plant) -> SimulatorTruth:
    """The simulator's true scene — the viewer's only read of simulator state (``--view-truth``)."""
    from hero.sim.objects import BODY_PREFIX

    truth = plant.privileged
    m, d = truth.model, truth.data
    objects = {}
    for b in range(m.nbody):
        name = m.body(b).name
        if name.startswith(BODY_PREFIX):
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = d.xmat[b].reshape(3, 3), d.xpos[b]
            objects[name[len(BODY_PREFIX) :]] = T
    return SimulatorTruth(
        T_world_pelvis=truth.pelvis_pose(), T_world_palm={h: truth.palm_pose(h) for h in Hand}, T_world_object=objects
    )


def show_truth(viewer: Viewer, truth: SimulatorTruth) -> None:
    """Draw the simulator's truth under ``/simulator_truth``, every node labelled as such."""
    viewer.show_frame("/simulator_truth/pelvis", truth.T_world_pelvis, 0.12, label="pelvis (simulator truth)")
    for h, T in truth.T_world_palm.items():
        viewer.show_frame(f"/simulator_truth/palm_{h.value}", T, 0.05, label=f"{h.value} palm (simulator truth)")
    for name, T in truth.T_world_object.items():
        viewer.show_frame(f"/simulator_truth/object_{name}", T, 0.06, label=f"{name} (simulator truth)")


# ---------------------------------------------------------------------- sources
class ProprioceptionSource:
    """Robot state from any :class:`~hero.robot.interface.RobotInterface` (the simulator, or a real G1 whose
    ``read()`` decodes LowState over DDS) and a base odometry: encoders for the joints, the odometry for the
    pelvis. The odometry is reset at the first read (the heading frame of that moment is the world)."""

    def __init__(self, robot: RobotInterface, odometry: BaseOdometry):
        self.robot, self.odometry = robot, odometry
        self._started = False
        self._last_time = -np.inf

    def __call__(self) -> RobotState | None:
        obs = self.robot.read()
        if not self._started:
            self.odometry.reset(obs)
            self._started = True
        elif obs.time <= self._last_time:
            return None  # no new reading since the last call
        self._last_time = obs.time
        return RobotState(
            time=obs.time, q=obs.q, q_hands=obs.q_hands, T_world_pelvis=self.odometry.T_heading_pelvis(obs)
        )


REPLAY_REQUIRED = ("time", "q", "pelvis_world")


class ReplaySource:
    """A recorded reach (``hero reach``'s ``log.npz``) as robot states, one per control step.

    The pelvis is the loop's own estimate when the log has it (``pelvis_estimated``); older logs carry only the
    simulator's pelvis position, drawn upright."""

    def __init__(self, path: str | Path):
        path = Path(path)
        if path.is_dir():
            path = path / "log.npz"
        if not path.is_file():
            raise InvalidInputError(
                f"no recorded run at {path}: `hero view` replays a `hero reach` output folder (its log.npz)"
            )
        try:
            with np.load(path, allow_pickle=False) as z:
                self.arrays = {k: z[k] for k in z.files}
        except (OSError, ValueError) as exc:
            raise InvalidInputError(f"{path} is not a readable NPZ log: {exc}") from exc
        missing = [k for k in REPLAY_REQUIRED if k not in self.arrays]
        if missing:
            raise InvalidInputError(
                f"{path} lacks {', '.join(missing)}: `hero view` replays `hero reach` logs "
                f"(grasp logs record no joint angles; watch a grasp live with `hero grasp --view`)"
            )
        a = self.arrays
        self.time = np.asarray(a["time"], float)
        n = len(self.time)
        q = a.get("q_measured", a["q"])
        if n < 1 or q.shape != (n, g1.NUM_BODY_JOINTS):
            raise InvalidInputError(
                f"{path}: q must be (T, {g1.NUM_BODY_JOINTS}) for T = {n} time steps, got {q.shape}"
            )
        self.q = np.asarray(q, float)
        self.path = path
        self.estimated_base = "pelvis_estimated" in a and a["pelvis_estimated"].shape == (n, 4, 4)
        if self.estimated_base:
            self.T_world_pelvis = np.asarray(a["pelvis_estimated"], float)
        else:
            self.T_world_pelvis = np.tile(np.eye(4), (n, 1, 1))
            self.T_world_pelvis[:, :3, 3] = a["pelvis_world"]
        nh = len(g1.HAND_JOINTS[Hand.LEFT])
        qh = a.get("q_hands")
        self.q_hands = np.asarray(qh, float) if qh is not None and qh.shape == (n, 2 * nh) else np.zeros((n, 2 * nh))
        self._next = 0

    def __len__(self) -> int:
        return len(self.time)

    def state(self, i: int) -> RobotState:
        nh = len(g1.HAND_JOINTS[Hand.LEFT])
        return RobotState(
            time=float(self.time[i]),
            q=self.q[i],
            T_world_pelvis=self.T_world_pelvis[i],
            q_hands={Hand.LEFT: self.q_hands[i, :nh], Hand.RIGHT: self.q_hands[i, nh:]},
        )

    def __call__(self) -> RobotState | None:
        """The next recorded state (None once the recording has ended)."""
        if self._next >= len(self):
            return None
        self._next += 1
        return self.state(self._next - 1)

    def palm_path(self, hand: Hand, kinematics=None) -> np.ndarray:
        """Where the robot believed its palm was (FK of the recorded joints on the recorded base), N×3."""
        from hero.kinematics.fk import Kinematics

        kin = kinematics or Kinematics()
        return np.array(
            [compose(self.T_world_pelvis[i], kin.T_pelvis_palm(hand, self.q[i]))[:3, 3] for i in range(len(self))]
        )


def replay(
    viewer: Viewer,
    source: ReplaySource,
    speed: float = 1.0,
    repeat: bool = False,
    stop: threading.Event | None = None,
    progress: Callable[[float], None] | None = None,
) -> int:
    """Play a recording at ``speed`` × real time (0: as fast as possible), once or until ``stop``; returns the
    number of states drawn."""
    stop = stop or threading.Event()
    drawn = 0
    while not stop.is_set():
        pacer = Pacer(speed)
        for i in range(len(source)):
            if stop.is_set():
                break
            state = source.state(i)
            pacer.wait(state.time)
            viewer.update(state)
            drawn += 1
            if progress is not None:
                progress((i + 1) / len(source))
        if not repeat:
            break
    return drawn


# ---------------------------------------------------------------------- live tasks
class LoopFollower:
    """The per-step callback for ``ReachEpisode.run(frame_callback=…)`` and ``GraspEpisode.run(on_step=…)``:
    after each control step it draws what the HERO loop measured (encoders), estimated (odometry, palm) and
    planned (the palm target, the commanded goal, the reference's palm path, the planner's obstacles), at most
    ``max_rate_hz`` times a second and paced to ``speed`` × real time. ``truth`` (a callable returning
    :class:`SimulatorTruth`) adds the simulator's true poses, labelled."""

    def __init__(
        self, viewer: Viewer, loop: HeroLoop, speed: float = 1.0, truth: Callable[[], SimulatorTruth] | None = None
    ):
        self.viewer, self.loop, self.truth = viewer, loop, truth
        self.pacer = Pacer(speed)
        self._trajectory = None
        self._world = None
        self._target = None
        self._command = None

    def __call__(self, plant=None) -> None:
        step = self.loop.last_step
        if step is None:
            return
        self.pacer.wait(step.time)
        if self.viewer.ready():
            self.draw()

    def draw(self) -> None:
        """Draw the loop's latest step now (the end of a run calls this so the last pose is shown)."""
        step, loop, v = self.loop.last_step, self.loop, self.viewer
        if step is None:
            return
        v.update_robot(step.obs.q, step.obs.q_hands, step.T_heading_pelvis_est, time_s=step.time)
        v.show_frame("/estimate/palm", step.T_heading_palm_est, 0.05)
        world = loop.planner.world
        if world is not self._world:
            self._world = world
            v.show_boxes("/obstacles", world.obstacles)
        if loop.trajectory is not self._trajectory and loop.trajectory is not None:
            self._trajectory = traj = loop.trajectory
            palm = np.einsum("nij,njk->nik", traj.T_heading_pelvis, traj.T_pelvis_palm[traj.hand])[:, :3, 3]
            v.show_path("/plan/palm_path", palm)
        target = getattr(loop, "T_heading_target", None)
        if target is not None and (self._target is None or not np.array_equal(target, self._target)):
            self._target = target.copy()
            v.show_frame("/plan/palm_target", target, 0.1, label=f"{loop.hand.value} palm target")
        command = getattr(loop, "T_heading_command", None)
        if command is not None and (self._command is None or not np.array_equal(command, self._command)):
            self._command = command.copy()
            v.show_frame("/plan/palm_command", command, 0.06)
        if self.truth is not None:
            show_truth(v, self.truth())


def show_perception(viewer: Viewer, perception, frame, T_world_base: np.ndarray) -> None:
    """What perception found, fixed in the world at the pose the robot had when it looked: the object's
    point cloud, the chosen jaw grasp, the Dex-3 palm target (and pre-grasp), the camera and its image
    with the detection box and mask."""
    from hero.perception.pipeline import annotate

    T = _check_pose(T_world_base, "T_world_base")
    cloud = perception.object_cloud
    viewer.show_cloud("/perception/object_cloud", transform_points(T, cloud.points), cloud.colors)
    viewer.show_frame(
        "/perception/grasp",
        T @ perception.selection.grasp.T_base_grasp,
        0.05,
        label=f"grasp ({perception.detection.label})",
    )
    dex3 = perception.dex3
    viewer.show_frame("/perception/dex3_palm", T @ dex3.T_base_palm, 0.08, label=f"{dex3.hand.value} palm target")
    if dex3.pregrasp_required:
        viewer.show_frame("/perception/dex3_pregrasp", T @ dex3.T_base_pregrasp, 0.06, label="pre-grasp")
    viewer.show_camera("/perception/camera", T @ frame.T_base_camera, frame.intrinsics)
    viewer.show_image(annotate(frame, perception))


class GraspViewerHooks:
    """``on_step`` and ``on_phase`` for ``GraspEpisode.run``: the loop follower, the perception result when the
    robot has perceived, the phase in the status panel."""

    def __init__(
        self, viewer: Viewer, loop: HeroLoop, speed: float = 1.0, truth: Callable[[], SimulatorTruth] | None = None
    ):
        self.viewer = viewer
        self.follower = LoopFollower(viewer, loop, speed, truth)

    def on_step(self, plant=None) -> None:
        self.follower(plant)

    def on_phase(self, name: str, info: Mapping[str, Any]) -> None:
        self.viewer.set_status("phase", f"{name} done")
        perception, frame = info.get("perception"), info.get("frame")
        if perception is not None and frame is not None and info.get("T_heading_pelvis") is not None:
            show_perception(self.viewer, perception, frame, info["T_heading_pelvis"])
            self.viewer.set_status("object", f"{perception.detection.label} with the {perception.dex3.hand.value} hand")

    def finish(self, outcome: str, frame=None, perception=None) -> None:
        """The end of the trial: the last pose, the outcome, and the raw camera image when perception found
        nothing to draw."""
        self.follower.draw()
        self.viewer.set_status("phase", f"finished: {outcome}")
        if perception is None and frame is not None:
            self.viewer.show_image(np.asarray(frame.rgb, dtype=np.uint8))
