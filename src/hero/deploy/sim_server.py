"""``hero sim-server``: the project's simulated G1 served over DDS as the robot serves itself (unitree_mujoco style).

* ``rt/lowstate`` (LowState_, CRC signed, ``tick`` in ms of simulated time), ``rt/secondary_imu`` and the Dex-3
  states (``rt/lf/dex3/*/state``, ``--hand-state-hz``) after every 500 Hz physics step;
* ``rt/lowcmd`` through the real motor law τ = kp(q* − q) + kd(q̇* − q̇) + τ_ff with the gains each LowCmd_ carries
  (the plant's own PD when they are the configured gains; otherwise the torque of that law, re-evaluated at every
  physics step from the encoders). A LowCmd_ with a bad CRC or the wrong ``mode_machine`` is dropped and counted,
  a motor whose mode is 0 gives no torque — as on the robot;
* Dex-3 commands as the fingers' closure (the plant's hands take a closure in [0, 1]);
* the motion-switcher RPC (``--motion-mode ai``: low-level commands are ignored until a ReleaseMode);
* with ``--camera-hz`` the head camera's RGB-D frames (``hero/sim/head_camera``), rendered in a process of its own.

Until its first LowCmd_ (and while the built-in controller holds the robot, ``--motion-mode ai``) simulated time
stands still at the plant's reset: the G1 cannot stand on a joint-position hold with its gains alone, and a robot
waits on its hoist or in the built-in controller; states keep flowing at 500 Hz. When commands stop arriving it keeps applying the last one, as
unitree_mujoco does (``--command-timeout`` switches to damping instead). Lock-step (``--lockstep``): one control
period of physics per new lock-step number in LowCmd_.reserve[0]; the LowState_ after it acknowledges the number
in its reserve[0] (reserve[2] = 1 says the server is in lock-step) — deterministic across processes.

Non-robot topics: ``hero/sim/control`` takes fault injections and resets, ``hero/sim/event`` reports what the
server did with its monotonic clock. :class:`SimulatorTruth` is the only code here that reads the simulator beyond
the robot's sensors: the true palm and pelvis poses for judging, written to ``--truth-log``, and the state the
camera process renders.
"""

from __future__ import annotations

import json
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hero.deploy.cdr import encode_signed, received_crc_ok
from hero.deploy.dds import (
    LOOPBACK,
    SIM_DOMAIN,
    TOPIC_HAND_CMD,
    TOPIC_HAND_STATE,
    TOPIC_LOWCMD,
    TOPIC_LOWSTATE,
    TOPIC_SECONDARY_IMU,
    TOPIC_SIM_CONTROL,
    TOPIC_SIM_EVENT,
    DdsConfig,
    participant,
    qos_history,
    qos_reliable,
    rpc_topics,
    write_bytes,
)
from hero.deploy.remote import encode_remote
from hero.errors import InvalidInputError
from hero.geometry import matrix_from_quat, quat_multiply, rpy_from_matrix
from hero.robot import g1
from hero.robot.g1 import Hand
from hero.robot.interface import JointCommand

log = logging.getLogger("hero.deploy.sim_server")

LOCKSTEP_FLAG = 1  # LowState_.reserve[2] of a lock-step server (a robot leaves it 0)
MODE_MACHINE_G1_29DOF = 5  # unitree_mujoco unitree_sdk2_bridge.h G1Bridge: 5 = 29-DoF (4 = 23-DoF)
SCENES_BUILTIN = ("reach", "empty")
COMMAND_KINDS = ("hold", "position", "damping", "zero_torque", "ignored")
_REMOTE_IDLE, _REMOTE_STOP = encode_remote(set()), encode_remote({"select"})  # the stop button (safety default)


@dataclass(frozen=True)
class SimServerConfig:
    dds: DdsConfig = field(default_factory=lambda: DdsConfig(domain=SIM_DOMAIN, interface=LOOPBACK))
    robot: str | None = None  # None: the nominal model; a twin name (sim.twin): a digital twin
    scene: str = "reach"  # reach: the reach task's table; empty: the floor; or a grasp scene (sim.grasp_scenes)
    table_height: float | None = 0.74  # reach scene (tasks.reach.ReachConfig defaults)
    table_edge_x: float = 0.30
    scene_seed: int = 0  # grasp scenes: object placement
    lockstep: bool = False
    control_dt: float = 0.02  # one lock-step: 10 physics steps of 2 ms
    truth_log: str | None = None  # JSONL of the true palm / pelvis poses per control period (judging only)
    camera_hz: float = 0.0  # head-camera frames per second (0: off)
    mode_machine: int = MODE_MACHINE_G1_29DOF
    motion_mode: str = ""  # "" released; "ai": the built-in controller holds the robot until ReleaseMode
    command_timeout: float | None = None  # s without LowCmd_ before damping; None: keep the last command
    hand_state_hz: float = 500.0  # with LowState (unitree_mujoco publishes both per step)
    seed: int = 0
    model_file: str | None = None
    seconds: float | None = None  # stop after this much simulated time (None: until stopped)

    def __post_init__(self) -> None:
        from hero.sim.grasp_scenes import scene_names

        if self.scene not in SCENES_BUILTIN + scene_names():
            raise InvalidInputError(f"unknown scene {self.scene!r}; valid: {', '.join(SCENES_BUILTIN + scene_names())}")
        if self.scene not in SCENES_BUILTIN and self.grasp_setup().motion is not None:
            raise InvalidInputError(f"{self.scene}: its object is moved by the in-process grasp task only")
        if self.robot is not None:
            from hero.sim.twin import resolve_seed

            resolve_seed(self.robot)
        if self.table_height is not None:
            from hero.sim.scene import TableConfig

            TableConfig(height=self.table_height, edge_x=self.table_edge_x)
        if not 0.0 <= self.camera_hz <= 30.0:
            raise InvalidInputError(f"camera rate must lie in [0, 30] Hz, got {self.camera_hz}")
        if not 0 <= self.mode_machine <= 255:
            raise InvalidInputError(f"mode_machine must lie in [0, 255], got {self.mode_machine}")
        if self.command_timeout is not None and not (math.isfinite(self.command_timeout) and self.command_timeout > 0):
            raise InvalidInputError(f"command timeout must be a positive number of seconds, got {self.command_timeout}")
        if not 1.0 <= self.hand_state_hz <= 500.0:
            raise InvalidInputError(f"hand state rate must lie in [1, 500] Hz, got {self.hand_state_hz}")
        if self.seconds is not None and not (math.isfinite(self.seconds) and self.seconds > 0):
            raise InvalidInputError(f"seconds must be positive, got {self.seconds}")
        if not 0.004 <= self.control_dt <= 0.1:
            raise InvalidInputError(f"control_dt must lie in [0.004, 0.1] s, got {self.control_dt}")

    def grasp_setup(self):
        """The grasp scene's setup (``hero.sim.grasp_scenes.GraspSetup``), or None for the reach and empty scenes."""
        if self.scene in SCENES_BUILTIN:
            return None
        from hero.sim.grasp_scenes import make_setup

        return make_setup(self.scene, seed=self.scene_seed)

    def plant_config(self):
        """The plant the server steps: 500 Hz physics, one physics step per ``send`` (the server is the motor
        driver), the scene, the twin."""
        from hero.sim import PlantConfig, SceneConfig, TableConfig
        from hero.sim.camera import HeadCameraMount
        from hero.sim.twin import DigitalTwin

        if self.scene == "reach":
            tables = (
                () if self.table_height is None else (TableConfig(height=self.table_height, edge_x=self.table_edge_x),)
            )
            scene = SceneConfig(tables=tables, model_file=self.model_file)
        elif self.scene == "empty":
            scene = SceneConfig(model_file=self.model_file)
        else:
            from dataclasses import replace

            scene = replace(self.grasp_setup().scene_config(), model_file=self.model_file)
        if self.camera_hz > 0 and not any(isinstance(b, HeadCameraMount) for b in scene.builders):
            from dataclasses import replace

            scene = replace(scene, builders=scene.builders + (HeadCameraMount(),))
        twin = None if self.robot is None else DigitalTwin(self.robot)
        return PlantConfig(scene=scene, control_decimation=1, seed=self.seed, twin=twin)


class SimulatorTruth:
    """The simulator's truth, for judging only (the robot has none of it): true palm, pelvis and heading poses, the
    fall flag, in a grasp scene the target object's pose and whether it touches each hand, and the state snapshot
    the camera process renders. Writes the truth log (JSONL: a ``scene`` line, then one line per control period,
    flushed as written)."""

    def __init__(self, plant, path: str | None, scene: dict | None = None, grasp_setup=None):
        self.plant = plant
        self._file = None
        self._grasp = None
        if grasp_setup is not None:
            from hero.tasks.judging import GraspJudge

            self._grasp = GraspJudge(plant, grasp_setup)
        if path is not None:
            p = Path(path)
            p.parent.mkdir(parents=True, exist_ok=True)
            self._file = p.open("w", buffering=1)
            self.mark("scene", **(scene or {}))

    def record(self, tick: int, seq: int, kind: str, faults: list[str] | None = None) -> None:
        """One control period: ``kind`` is the command applied during it, ``faults`` those the published state shows."""
        if self._file is None:
            return
        pl = self.plant
        line = {
            "t": round(pl.time, 6),
            "tick": tick,
            "seq": seq,
            "command": kind,
            "fell": pl.privileged.fell(),
            "pelvis": _pose_list(pl.privileged.pelvis_pose()),
        }
        if faults:
            line["faults"] = faults
        line["heading"] = _pose_list(pl.privileged.heading_frame())
        for h in Hand:
            line[f"palm_{h.value}"] = _pose_list(pl.privileged.palm_pose(h))
        if self._grasp is not None:
            line["object"] = _pose_list(self._grasp.object_pose())
            for h in Hand:
                line[f"in_hand_{h.value}"] = self._grasp.in_hand(h)
        self._file.write(json.dumps(line) + "\n")

    def mark(self, event: str, **values) -> None:
        if self._file is not None:
            self._file.write(json.dumps({"event": event, "t": round(self.plant.time, 6), **values}) + "\n")

    def snapshot(self) -> tuple[np.ndarray, np.ndarray, float]:
        """qpos, qvel and time for the camera process."""
        return self.plant.privileged.data.qpos.copy(), self.plant.privileged.data.qvel.copy(), float(self.plant.time)

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


def _pose_list(T: np.ndarray) -> list[float]:
    from hero.geometry import quat_from_matrix

    return [round(float(v), 7) for v in (*T[:3, 3], *quat_from_matrix(T[:3, :3]))]


@dataclass
class _Faults:
    pause_until: float = 0.0  # monotonic: no LowState_ before then
    stop_button: bool = False
    imu_tilt: float = 0.0  # rad about the pelvis x axis, added to the published IMU orientation
    corrupt_crc: int = 0  # the next n LowState_ go out with a wrong CRC
    armed: str | None = None  # a fault whose first effect is still to be reported

    def active(self) -> list[str]:
        out = ["pause_state"] if time.monotonic() < self.pause_until else []
        return out + ["stop_button"] * self.stop_button + ["imu_tilt"] * bool(self.imu_tilt)


class SimServer:
    """The server (module docstring). ``run()`` blocks until ``stop()``, SIGINT or ``cfg.seconds``."""

    def __init__(self, cfg: SimServerConfig):
        from cyclonedds.pub import DataWriter
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic

        from hero.deploy.messages import (
            HandCmd_,
            HandState_,
            IMUState_,
            LowCmd_,
            LowState_,
            Request_,
            Response_,
            SimControl_,
            SimEvent_,
        )
        from hero.deploy.motion_switcher import MotionSwitcherService
        from hero.sim import Plant

        self.cfg = cfg
        self.plant = Plant(cfg.plant_config())
        setup = cfg.grasp_setup()
        scene = {"scene": cfg.scene, "scene_seed": cfg.scene_seed, "seed": cfg.seed, "robot": cfg.robot or "nominal"}
        if setup is not None:
            scene["target"] = setup.target
        self.truth = SimulatorTruth(self.plant, cfg.truth_log, scene, setup)
        self.physics_dt = float(self.plant.privileged.model.opt.timestep)
        self.steps_per_control = max(1, round(cfg.control_dt / self.physics_dt))
        self._kp = np.array([m.kp for m in g1.BODY_MOTORS])
        self._kd = np.array([m.kd for m in g1.BODY_MOTORS])
        self._effort = np.array([m.effort for m in g1.BODY_MOTORS])
        self.motion = MotionSwitcherService(cfg.motion_mode)

        dp = participant(cfg.dds)
        self._lowcmd = DataReader(dp, Topic(dp, TOPIC_LOWCMD, LowCmd_), qos=qos_history(64))
        self._lowstate = DataWriter(dp, Topic(dp, TOPIC_LOWSTATE, LowState_))
        self._imu2 = DataWriter(dp, Topic(dp, TOPIC_SECONDARY_IMU, IMUState_))
        self._hand_cmd = {
            h: DataReader(dp, Topic(dp, TOPIC_HAND_CMD[h.value], HandCmd_), qos=qos_history(8)) for h in Hand
        }
        self._hand_state = {h: DataWriter(dp, Topic(dp, TOPIC_HAND_STATE[h.value], HandState_)) for h in Hand}
        req, resp = rpc_topics("motion_switcher")
        self._rpc_req = DataReader(dp, Topic(dp, req, Request_), qos=qos_reliable(8))
        self._rpc_resp = DataWriter(dp, Topic(dp, resp, Response_), qos=qos_reliable(8))
        self._control = DataReader(dp, Topic(dp, TOPIC_SIM_CONTROL, SimControl_), qos=qos_reliable(16))
        self._events = DataWriter(dp, Topic(dp, TOPIC_SIM_EVENT, SimEvent_), qos=qos_reliable(64))
        self._SimEvent = SimEvent_

        self._state_msg = LowState_()
        self._hand_msgs = {h: HandState_() for h in Hand}
        self.counts = {
            "lowcmd": 0,
            "crc_dropped": 0,
            "wrong_mode_machine": 0,
            "lost": 0,
            "states": 0,
            "overruns": 0,
            "ignored": 0,
        }
        self._event_seq = 0
        self._last_publish = 0.0
        self._camera = None
        self._stopped = False
        self.reset()

    # ------------------------------------------------------------------ lifecycle
    def reset(self) -> None:
        self.plant.reset()
        self._cmd: dict | None = None  # the last accepted LowCmd_ as arrays
        self._kind = "hold"
        self._last_cmd_monotonic: float | None = None
        self._hand_closure = {h: 0.0 for h in Hand}
        self._hand_seq = {h: 0 for h in Hand}
        self._stepped_seq = 0
        self._pending_seq = 0
        self._last_counter: int | None = None
        self._faults = _Faults()
        self._tau_est = np.zeros(g1.NUM_BODY_JOINTS)
        self._physics_steps = 0

    def stop(self) -> None:
        self._stopped = True

    def close(self) -> None:
        self.truth.close()
        if self._camera is not None:
            self._camera.close()
            self._camera = None

    def run(self) -> None:
        if self.cfg.camera_hz > 0:
            from hero.deploy.sim_camera import CameraProcess

            self._camera = CameraProcess(self.cfg)
        try:
            if self.cfg.lockstep:
                self._run_lockstep()
            else:
                self._run_realtime()
        finally:
            self.close()

    def _done(self) -> bool:
        return self._stopped or (self.cfg.seconds is not None and self.plant.time >= self.cfg.seconds - 1e-9)

    def _run_realtime(self) -> None:
        dt = self.physics_dt
        nxt = time.monotonic()
        camera_every = 1.0 / self.cfg.camera_hz if self.cfg.camera_hz > 0 else None
        next_frame = time.monotonic()
        while not self._done():
            self._poll()
            self._timeout_check()
            stepped = self.running
            self._physics_step()
            self._publish()
            if stepped and self._physics_steps % self.steps_per_control == 0:
                self.truth.record(self._tick(), self._stepped_seq, self._kind, self._faults.active())
            if camera_every is not None and time.monotonic() >= next_frame and self._camera.idle():
                self._camera.request(*self.truth.snapshot(), wait=False)
                next_frame += camera_every
            nxt += dt
            delay = nxt - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            elif delay < -0.05:  # more than 25 steps behind: let simulated time slip rather than race
                self.counts["overruns"] += 1
                nxt = time.monotonic()

    def _run_lockstep(self) -> None:
        camera_every = (
            max(1, round(1.0 / (self.cfg.camera_hz * self.cfg.control_dt))) if self.cfg.camera_hz > 0 else None
        )
        controls = 0
        last_publish = 0.0
        if camera_every is not None:
            self._camera.request(*self.truth.snapshot(), wait=True)
        while not self._done():
            self._poll(wait=0.002)
            if self._pending_seq > self._stepped_seq:
                self._await_hands(self._pending_seq)
                seq = self._pending_seq
                for _ in range(self.steps_per_control):
                    self._physics_step()
                self._stepped_seq = seq
                controls += 1
                self.truth.record(self._tick(), seq, self._kind, self._faults.active())
                if camera_every is not None and controls % camera_every == 0:
                    self._camera.request(*self.truth.snapshot(), wait=True)
                self._publish(hands=True)
                last_publish = time.monotonic()
            elif time.monotonic() - last_publish > 0.01:  # keep-alive while the client computes
                self._publish(hands=True)
                last_publish = time.monotonic()

    # ------------------------------------------------------------------ inputs
    def _poll(self, wait: float = 0.0) -> None:
        if wait > 0:
            end = time.monotonic() + wait
            got = self._take_commands()
            while not got and time.monotonic() < end:
                time.sleep(0.0002)
                got = self._take_commands()
        else:
            self._take_commands()
        for h, r in self._hand_cmd.items():
            for m in r.take(N=8):
                if hasattr(m, "motor_cmd") and len(m.motor_cmd) == 7:
                    self._hand_command(h, m)
        for req in self._rpc_req.take(N=8):
            if hasattr(req, "header"):
                self._rpc_resp.write(self.motion.handle(req))
                self._event("motion_mode", value=0.0 if self.motion.released else 1.0)
        for c in self._control.take(N=16):
            if hasattr(c, "command"):
                self._control_request(c.command, float(c.value))

    def _take_commands(self) -> bool:
        got = False
        for m in self._lowcmd.take(N=64):
            if not hasattr(m, "motor_cmd"):
                continue
            got = True
            self.counts["lowcmd"] += 1
            counter = int(m.reserve[1])
            if self._last_counter is not None and counter > self._last_counter + 1:
                self.counts["lost"] += counter - self._last_counter - 1
            self._last_counter = counter
            if not received_crc_ok(m):
                self.counts["crc_dropped"] += 1
                self._event("crc_dropped", value=float(self.counts["crc_dropped"]))
                continue
            if m.mode_machine != self.cfg.mode_machine:
                self.counts["wrong_mode_machine"] += 1
                continue
            self._accept(m)
        return got

    def _accept(self, m) -> None:
        motors = m.motor_cmd[: g1.NUM_BODY_JOINTS]
        cmd = {
            "enabled": np.array([x.mode == 1 for x in motors]),
            "q": np.array([x.q for x in motors]),
            "dq": np.array([x.dq for x in motors]),
            "tau": np.array([x.tau for x in motors]),
            "kp": np.array([x.kp for x in motors]),
            "kd": np.array([x.kd for x in motors]),
            "seq": int(m.reserve[0]),
        }
        kind = _classify(cmd)
        cmd["exact"] = bool(
            np.all(cmd["enabled"])
            and np.allclose(cmd["kp"], self._kp, rtol=1e-5, atol=0)
            and np.allclose(cmd["kd"], self._kd, rtol=1e-5, atol=0)
        )
        if not self.motion.released:
            self.counts["ignored"] += 1
            kind = "ignored"
        elif kind == "damping" and self._kind != "damping":
            self._event("damping")
        if kind != "ignored":
            if self._cmd is None:
                self._event("running")
            self._cmd = cmd
        self._kind = kind
        self._last_cmd_monotonic = time.monotonic()
        if self.cfg.lockstep and cmd["seq"] > self._pending_seq:
            self._pending_seq = cmd["seq"]

    def _hand_command(self, hand: Hand, m) -> None:
        kp = np.array([x.kp for x in m.motor_cmd])
        self._hand_seq[hand] = max(self._hand_seq[hand], int(m.reserve[0]))
        if not np.all(kp > 0):
            return  # relaxed fingers: the plant's hands keep their last closure target
        self._hand_closure[hand] = closure_from_targets(hand, np.array([x.q for x in m.motor_cmd]))

    def _await_hands(self, seq: int, timeout: float = 0.05) -> None:
        """Lock-step: the hand commands of this step come on their own topics; wait briefly for them."""
        end = time.monotonic() + timeout
        while any(0 < self._hand_seq[h] < seq for h in Hand) and time.monotonic() < end:
            time.sleep(0.0002)
            for h, r in self._hand_cmd.items():
                for m in r.take(N=8):
                    if hasattr(m, "motor_cmd") and len(m.motor_cmd) == 7:
                        self._hand_command(h, m)

    def _control_request(self, command: str, value: float) -> None:
        f = self._faults
        if command == "reset":
            self.reset()
            self.truth.mark("reset")
            self._event("reset")
        elif command == "pause_state":
            f.pause_until = time.monotonic() + max(0.0, value)
            self._event("pause_state", value=self._last_publish)  # value: when the last state went out
        elif command == "stop_button":
            f.stop_button, f.armed = value > 0, ("stop_button" if value > 0 else None)
        elif command == "imu_tilt":
            f.imu_tilt, f.armed = value, ("imu_tilt" if value else None)
        elif command == "corrupt_crc":
            f.corrupt_crc = max(0, int(value))
        elif command == "motion_mode":
            self.motion.mode = "ai" if value > 0 else ""
            self._event("motion_mode", value=0.0 if self.motion.released else 1.0)
        elif command == "counts":  # how many LowCmd_ arrived so far (a read-only client must not add any)
            self._event("counts", value=float(self.counts["lowcmd"]))
        else:
            log.warning("sim server: unknown control command %r", command)
            self._event("unknown_control")

    def _timeout_check(self) -> None:
        t = self.cfg.command_timeout
        if (
            t is not None
            and self._last_cmd_monotonic is not None
            and self._kind not in ("damping", "hold")
            and time.monotonic() - self._last_cmd_monotonic > t
        ):
            n = g1.NUM_BODY_JOINTS
            self._cmd = {
                "enabled": np.ones(n, bool),
                "q": np.zeros(n),
                "dq": np.zeros(n),
                "tau": np.zeros(n),
                "kp": np.zeros(n),
                "kd": self._kd.copy(),
                "seq": self._stepped_seq,
            }
            self._kind = "damping"
            self._event("command_timeout")

    # ------------------------------------------------------------------ physics
    def _joint_command(self) -> JointCommand:
        """This physics step's command for the plant's PD actuators (module docstring)."""
        c = self._cmd
        if c.get("exact"):
            self._tau_est = None
            return JointCommand(
                q_target=c["q"], dq_target=c["dq"], tau_ff=c["tau"], hand_closure=dict(self._hand_closure)
            )
        obs = self.plant.read()
        cmd = motor_law_command(c, obs.q, obs.dq, self._effort, self._hand_closure)
        self._tau_est = cmd.tau_ff
        return cmd

    @property
    def running(self) -> bool:
        """Whether simulated time advances: a command has been accepted and no built-in controller holds."""
        return self._cmd is not None and self.motion.released

    def _physics_step(self) -> None:
        if not self.running:
            return
        self.plant.send(self._joint_command())
        self._physics_steps += 1

    def _tick(self) -> int:
        return int(round(self.plant.time / 1e-3))

    # ------------------------------------------------------------------ outputs
    def _publish(self, hands: bool | None = None) -> None:
        f = self._faults
        now = time.monotonic()
        if now < f.pause_until:
            return
        obs = self.plant.read()
        msg = self._state_msg
        msg.tick = self._tick() & 0xFFFFFFFF
        msg.mode_machine = self.cfg.mode_machine
        msg.mode_pr = 0
        tau = self._estimated_torque(obs)
        enabled = self._cmd["enabled"] if self._cmd is not None else np.ones(g1.NUM_BODY_JOINTS, bool)
        q, dq, tl = obs.q.tolist(), obs.dq.tolist(), tau.tolist()
        for i in range(g1.NUM_BODY_JOINTS):
            s = msg.motor_state[i]
            s.q, s.dq, s.tau_est, s.mode = q[i], dq[i], tl[i], int(enabled[i])
        quat = obs.quat_imu
        if f.imu_tilt:
            half = 0.5 * f.imu_tilt
            quat = quat_multiply(quat, np.array([math.cos(half), math.sin(half), 0.0, 0.0]))
        imu = msg.imu_state
        imu.quaternion = [float(v) for v in quat]
        imu.gyroscope = [float(v) for v in obs.gyro]
        imu.accelerometer = [float(v) for v in obs.accel]
        imu.rpy = list(_rpy(quat))
        msg.wireless_remote = _REMOTE_STOP if f.stop_button else _REMOTE_IDLE
        msg.reserve[0] = self._stepped_seq
        msg.reserve[1] = self._last_counter or 0
        msg.reserve[2] = LOCKSTEP_FLAG if self.cfg.lockstep else 0
        data = encode_signed(msg)
        if f.corrupt_crc > 0:
            data = data[:-4] + bytes(b ^ 0xFF for b in data[-4:])
            f.corrupt_crc -= 1
        write_bytes(self._lowstate, data)
        self._last_publish = time.monotonic()
        write_bytes(self._imu2, imu.serialize())
        self.counts["states"] += 1
        if f.armed is not None:
            self._event(f"fault:{f.armed}")
            f.armed = None
        every = max(1, round(500.0 / self.cfg.hand_state_hz))
        if hands or (hands is None and self._physics_steps % every == 0):
            self._publish_hands(obs)

    def _publish_hands(self, obs) -> None:
        from hero.deploy.real_g1 import HAND_WIRE_FROM_OURS

        for h in Hand:
            m = self._hand_msgs[h]
            q = obs.q_hands[h][HAND_WIRE_FROM_OURS].tolist()
            for k, s in enumerate(m.motor_state):
                s.q, s.mode = q[k], 1
            self._hand_state[h].write(m)

    def _estimated_torque(self, obs) -> np.ndarray:
        """What the motor drivers report: the commanded law at the encoders, clipped to the effort limit."""
        if self._tau_est is not None:
            return self._tau_est
        c = self._cmd
        if c is None:
            return np.zeros(g1.NUM_BODY_JOINTS)
        return np.clip(
            c["kp"] * (c["q"] - obs.q) + c["kd"] * (c["dq"] - obs.dq) + c["tau"], -self._effort, self._effort
        )

    def _event(self, name: str, value: float = 0.0) -> None:
        self._event_seq += 1
        self._events.write(self._SimEvent(seq=self._event_seq, name=name, monotonic=time.monotonic(), value=value))


def motor_law_command(
    c: dict, q: np.ndarray, dq: np.ndarray, effort: np.ndarray, hand_closure: dict[Hand, float]
) -> JointCommand:
    """A LowCmd_ whose gains are not the plant's as a command the plant's PD applies: the torque of the motor law
    τ = kp(q* − q) + kd(q̇* − q̇) + τ_ff at the encoders (0 for a disabled motor), clipped to the effort limit, as
    feed-forward around the measured state (exact at the start of the physics step)."""
    en = c["enabled"]
    torque = np.where(en, c["kp"] * (c["q"] - q) + c["kd"] * (c["dq"] - dq) + c["tau"], 0.0)
    return JointCommand(
        q_target=q, dq_target=dq, tau_ff=np.clip(torque, -effort, effort), hand_closure=dict(hand_closure)
    )


def closure_from_targets(hand: Hand, q_wire: np.ndarray) -> float:
    """The closure in [0, 1] whose preset (robot.g1.hand_pose) is nearest to Dex-3 targets in wire order."""
    from hero.deploy.real_g1 import HAND_OURS_FROM_WIRE

    q = np.asarray(q_wire, float)[HAND_OURS_FROM_WIRE]
    preset = g1.hand_pose(hand, 1.0)
    return float(np.clip(q @ preset / (preset @ preset), 0.0, 1.0))


def _classify(cmd: dict) -> str:
    en, kp, kd, tau = cmd["enabled"], cmd["kp"], cmd["kd"], cmd["tau"]
    if not np.any(en) or (np.all(kp == 0) and np.all(kd == 0) and np.all(tau == 0)):
        return "zero_torque"
    if np.all(en) and np.all(kp == 0) and np.all(tau == 0) and np.any(kd > 0):
        return "damping"
    return "position"


def _rpy(quat) -> tuple[float, float, float]:
    """Roll, pitch, yaw (rad, ZYX) of a w, x, y, z quaternion."""
    return tuple(float(v) for v in rpy_from_matrix(matrix_from_quat(np.asarray(quat, float))))
