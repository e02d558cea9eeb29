"""Route A to π_t on CPU: DAgger from the model-based whole-body controller (``wbc``).

Each iteration, worker processes run episodes in the project's plant: the HERO loop (analytical FK, analytical
leg odometry, reach IK, planner, replanning, goal adjustment) drives the robot to random reach-benchmark-like
goals over a table, with the episode's domain randomisation (``sim.randomization``). The student's inputs — ΔE
included — are the loop's, exactly as at run time. At every step the teacher, which may use privileged state
(:func:`teacher_input`), labels the state with
its command as one equivalent position target per joint, q* + (τ_ff + kd·q̇*)/kp: the plant's own motor
setpoint. A step executes the teacher with probability β_i (iteration 0: the teacher only), else the student.
The dataset aggregates over iterations; the student trains on all of it, is exported to ONNX, and the next
iteration's workers roll it out.

The teacher's ΔE integral is re-anchored to the executed action before each label (:class:`DaggerTracker`):
its label is then "the executed targets, one integral step on", a function of what the student observes. The
legs and waist get exploration noise on top (DART), which the re-anchoring leaves out.

Files (resumable: a rerun of the same command continues where it stopped): ``metadata.json`` (configuration,
command), ``data/iter_XX/ep_XXXXX.npz`` (one episode each, written atomically), ``iter_XX/student.pt`` and
``iter_XX/policy.onnx`` (the student after iteration XX), ``history.json``, ``curves.png``, and the final
``policy.onnx`` / ``policy.json`` / ``student.pt``.
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from hero.control.policy_contract import (
    ACTION_CLIP,
    ACTION_DIM,
    FRAME_DIM,
    HISTORY_LENGTH,
    LOWER_ACTIONS,
    PolicyState,
    action_from_targets,
    history_index,
    joint_targets,
    kd,
    kp,
)
from hero.control.tracker import TrackerInput
from hero.errors import HeroError, InvalidInputError
from hero.robot.interface import JointCommand, Proprioception
from hero.sim.randomization import RandomizationConfig

FORMAT_VERSION = "hero-dagger-1"
TEACHERS = ("wbc", "wbc_plain")  # control.registry names: wbc limit-aware, wbc_plain the plain ΔE step
# Training targets are drawn with reach-benchmark seeds from this base up (TARGET_SEED_BASE + 10⁸·seed +
# 10⁵·iteration + episode); the benchmarks use seed 0 (reach, stress) and 123 (speed), so the sets never meet.
TARGET_SEED_BASE = 7_000_000
MAX_TARGET_TRIES = 12  # candidates drawn per goal before the episode gives up on it
VALIDATION_EVERY = 20  # every 20th episode of an iteration is held out for the validation loss
NOISY_ACTIONS = LOWER_ACTIONS  # the exploration noise perturbs the legs and the waist


@dataclass(frozen=True)
class DaggerConfig:
    """Route A's schedule, data and optimiser (SI units)."""

    teacher: str = "wbc"
    iterations: int = 5
    episodes: int = 64  # per iteration
    goals_per_episode: int = 3  # reached one after another without a reset (each from where the last one ended)
    hold_seconds: tuple[float, float] = (3.0, 8.0)  # held after each reference ends, U(range)
    table_heights: tuple[float, float] = (0.50, 0.88)  # m, U(range): the benchmark's 0.50 / 0.74 / 0.88 m span
    # β_i, the probability that a step executes the teacher, per iteration (the last value repeats)
    beta: tuple[float, ...] = (1.0, 0.5, 0.25, 0.1, 0.0)
    # exploration noise on the executed leg and waist actions (DART): an AR(1) process per joint with this
    # stationary std (action units) and step correlation, so the data hold states pushed off the labels. The arms
    # get none: their labels integrate the executed action, so a perturbation there is accepted, not corrected
    action_noise: float = 0.02
    noise_correlation: float = 0.9
    updates: int = 400  # gradient steps after each iteration, on the aggregated data
    final_updates: int = 1500  # after the last iteration
    batch_size: int = 2048
    learning_rate: float = 1e-3
    weight_decay: float = 1e-2  # AdamW (paper appendix "Policy Training")
    huber_delta: float = 2.0  # in units of each output's scale (see normalization)
    action_skip: str = "arms"  # the arm head predicts the change of the previous arm action (policy_network)
    seed: int = 0
    workers: int = 2
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)
    # share of episodes on the nominal robot (no randomisation, delay or push; ours): the paper's palm-mass range
    # puts the average palm 1.1 kg above the nominal 0.46 kg, and the benchmarks run the nominal robot
    nominal_fraction: float = 0.3

    def __post_init__(self) -> None:
        if self.teacher not in TEACHERS:
            raise InvalidInputError(f"teacher must be one of {TEACHERS}, got {self.teacher!r}")
        if not 1 <= self.iterations <= 50:
            raise InvalidInputError(f"iterations must lie in [1, 50], got {self.iterations}")
        if not 2 <= self.episodes <= 100_000:
            raise InvalidInputError(f"episodes per iteration must lie in [2, 100000], got {self.episodes}")
        if not 1 <= self.goals_per_episode <= 20:
            raise InvalidInputError(f"goals per episode must lie in [1, 20], got {self.goals_per_episode}")
        lo, hi = self.hold_seconds
        if not 0.0 <= lo <= hi <= 60.0:
            raise InvalidInputError(f"hold seconds must be a range within [0, 60] s, got {self.hold_seconds}")
        lo, hi = self.table_heights
        if not 0.3 <= lo <= hi <= 1.2:
            raise InvalidInputError(f"table heights must be a range within [0.3, 1.2] m, got {self.table_heights}")
        if not self.beta or not all(0.0 <= b <= 1.0 for b in self.beta):
            raise InvalidInputError(f"β values must lie in [0, 1], got {self.beta}")
        if not (0 <= self.updates <= 10**6 and 0 <= self.final_updates <= 10**6):
            raise InvalidInputError(f"updates must lie in [0, 1e6], got {self.updates} / {self.final_updates}")
        if not (0 <= self.action_noise <= 1 and 0 <= self.noise_correlation < 1):
            raise InvalidInputError(
                f"action noise must lie in [0, 1] and its correlation in [0, 1), got "
                f"{self.action_noise} / {self.noise_correlation}"
            )
        from hero.train.policy_network import SKIPS

        if self.action_skip not in SKIPS:
            raise InvalidInputError(f"action_skip must be one of {SKIPS}, got {self.action_skip!r}")
        if not 16 <= self.batch_size <= 65536:
            raise InvalidInputError(f"batch size must lie in [16, 65536], got {self.batch_size}")
        if not (0 < self.learning_rate <= 1 and 0 <= self.weight_decay <= 1 and 0 < self.huber_delta <= 100):
            raise InvalidInputError("learning rate must lie in (0, 1], weight decay in [0, 1], Huber δ in (0, 100]")
        if not 0 <= self.seed < 10:
            raise InvalidInputError(
                f"seed must lie in [0, 9] (it selects a block of training target seeds), got {self.seed}"
            )
        if not 1 <= self.workers <= 64:
            raise InvalidInputError(f"workers must lie in [1, 64], got {self.workers}")
        if not 0 <= self.nominal_fraction <= 1:
            raise InvalidInputError(f"the nominal share of episodes must lie in [0, 1], got {self.nominal_fraction}")

    def beta_at(self, iteration: int) -> float:
        return float(self.beta[min(iteration, len(self.beta) - 1)])

    def updates_at(self, iteration: int) -> int:
        return self.final_updates if iteration == self.iterations - 1 else self.updates

    @classmethod
    def quick(cls, **overrides) -> DaggerConfig:
        """A few seconds per episode, two iterations, two updates each: for tests and smoke runs."""
        base = dict(
            iterations=2,
            episodes=4,
            goals_per_episode=1,
            hold_seconds=(0.5, 0.5),
            updates=2,
            final_updates=2,
            batch_size=256,
            beta=(1.0, 0.5),
        )
        base.update(overrides)
        return cls(**base)


# ---------------------------------------------------------------------------------------------- privileged
def teacher_input(plant, inp: TrackerInput, kinematics) -> TrackerInput:
    """The teacher's view of a step: the student's input with ΔE from the simulator's true joint positions and
    the true pelvis pose as the base estimate (world == heading frame at the episode's start). ``kinematics`` is
    the simulated robot's own (``Kinematics`` of its model); the state is read from ``qpos``, which is current,
    where MuJoCo's body poses lag one physics step behind after ``mj_step``.

    Every privileged read of the teacher's inputs happens here."""
    from hero.geometry import inverse_compose, make_pose, matrix_from_quat

    qpos = plant.privileged.qpos()
    r = plant.privileged.robot
    base = qpos[r.free_qpos : r.free_qpos + 7]
    T_world_pelvis = make_pose(matrix_from_quat(base[3:]), base[:3])
    q = qpos[r.body.qpos]
    delta = {h: inverse_compose(kinematics.T_pelvis_palm(h, q), ee) for h, ee in inp.ref.T_pelvis_palm.items()}
    return replace(inp, delta_ee=delta, T_heading_pelvis=T_world_pelvis)


def episode_failed(plant) -> bool:
    """Judging: the robot fell (the simulator's pelvis pose)."""
    return plant.privileged.fell()


# The teacher's bound on its ΔE integral (rad per joint). The controller's own 0.3 rad cannot hold the heaviest
# randomised palms (2.9 kg at 0.45 m needs ~0.7 rad at the shoulder through the arms' 14 N·m/rad PD).
TEACHER_MAX_CORRECTION = 1.0


_ROBOT = None


def _robot_model():
    """The nominal robot model, compiled once per process (the teacher's and the loop's kinematics share it)."""
    global _ROBOT
    if _ROBOT is None:
        from hero.robot.model import RobotModel

        _ROBOT = RobotModel.load()
    return _ROBOT


def make_teacher(name: str):
    """The model-based controller on the nominal robot model, as it runs on a real robot: its labels are then a
    function of what the student can observe (a teacher with the randomised masses in its model would label
    with loads the student only sees through its own previous actions)."""
    from hero.control.wbc import WBCConfig, WholeBodyController

    return WholeBodyController(
        WBCConfig(limit_aware_correction=name == "wbc", max_correction=TEACHER_MAX_CORRECTION), robot=_robot_model()
    )


# ---------------------------------------------------------------------------------------------- the tracker
class DaggerTracker:
    """Runs teacher and student on every step, records (frame, label), sends the β-mixed command."""

    name = "dagger"

    def __init__(
        self,
        plant,
        teacher,
        student,
        beta: float,
        rng: np.random.Generator,
        noise: float = 0.0,
        correlation: float = 0.0,
    ):
        from hero.kinematics.fk import Kinematics

        self.plant, self.teacher, self.student = plant, teacher, student
        self.kinematics = Kinematics(teacher.balance.robot)  # the simulated robot's own kinematics
        self.beta, self.rng = beta, rng
        self._noise_std, self._rho = noise, correlation
        self._noise = np.zeros(ACTION_DIM)
        self.state = PolicyState()
        self._kp, self._kd = kp(), kd()
        self._teacher_reset = True
        self._prev: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # executed targets, q_ref, teacher ff
        self.frames: list[np.ndarray] = []
        self.labels: list[np.ndarray] = []
        self.student_actions: list[np.ndarray] = []
        self.teacher_executed: list[bool] = []

    def reset(self, obs: Proprioception, T_heading_pelvis: np.ndarray | None = None) -> None:
        self.state.reset(obs.time)
        if self.student is not None:
            self.student.state.reset(obs.time)
        self._teacher_reset = True  # on the next step, with the teacher's own base pose

    def step(self, inp: TrackerInput) -> JointCommand:
        x = self.state.observe(inp)
        t_inp = teacher_input(self.plant, inp, self.kinematics)
        t = self.teacher
        if self._teacher_reset:
            t.reset(inp.obs, t_inp.T_heading_pelvis)
            self._teacher_reset = False
        elif not inp.reference_restarted and self._prev is not None:
            # re-anchor the ΔE integral to the executed targets: the correction those targets imply
            E_prev, q_ref_prev, ff_prev = self._prev
            c = E_prev[12:] - q_ref_prev[12:] - ff_prev[12:]
            t.correction = np.clip(c, -t.cfg.max_correction, t.cfg.max_correction)
        cmd = t.step(t_inp)
        ff = (cmd.tau_ff + self._kd * cmd.dq_target) / self._kp
        label = action_from_targets(cmd.q_target + ff, inp.ref.q_body)
        a_student = None
        if self.student is not None:
            a_student = self.student.run(x)
        use_teacher = a_student is None or self.rng.random() < self.beta
        intended = np.clip(label if use_teacher else a_student, -ACTION_CLIP, ACTION_CLIP)
        a = intended
        if self._noise_std > 0:
            step = self.rng.normal(0, self._noise_std, NOISY_ACTIONS.stop - NOISY_ACTIONS.start)
            self._noise[NOISY_ACTIONS] = self._rho * self._noise[NOISY_ACTIONS] + np.sqrt(1 - self._rho**2) * step
            a = intended + self._noise
        self.state.commit(a, inp.obs.time)
        a = self.state.last_action  # clipped as the policy's own actions are
        if self.student is not None:
            self.student.state.commit(a, inp.obs.time)
        q_target = joint_targets(a, inp.ref.q_body)
        # the integral is re-anchored to the intended targets: the noise is a disturbance, not a decision
        self._prev = (joint_targets(intended, inp.ref.q_body), np.asarray(inp.ref.q_body, dtype=float).copy(), ff)
        self.frames.append(self.state.history.vector()[-FRAME_DIM:].copy())
        self.labels.append(label.astype(np.float32))
        self.student_actions.append(
            np.full(ACTION_DIM, np.nan, np.float32) if a_student is None else a_student.astype(np.float32)
        )
        self.teacher_executed.append(bool(use_teacher))
        return JointCommand(q_target=q_target, hand_closure=dict(cmd.hand_closure))


class _OnnxStudent:
    """The previous iteration's exported student: its session and its own PolicyState (kept in step with the
    executed actions by DaggerTracker)."""

    def __init__(self, path: str):
        from hero.control.policy import PolicyTracker

        self._tracker = PolicyTracker(path)
        self.state = self._tracker.state

    def run(self, x: np.ndarray) -> np.ndarray:
        return self._tracker.run(x)


# ---------------------------------------------------------------------------------------------- one episode
def episode_seed(cfg: DaggerConfig, iteration: int, episode: int) -> int:
    return TARGET_SEED_BASE + 10**8 * cfg.seed + 10**5 * iteration + episode


def rollout_episode(cfg: DaggerConfig, iteration: int, episode: int, student_path: str | None) -> dict[str, np.ndarray]:
    """One randomised episode: ``goals_per_episode`` goals in a row, each reached and held; per-step frames and
    labels plus the judged outcome (true palm error over each hold's last second, falls)."""
    from hero.bench.targets import sample_reach_targets
    from hero.control.loop import HeroLoop, LoopConfig
    from hero.geometry import pose_error
    from hero.kinematics.fk import Kinematics
    from hero.kinematics.ik import IkConfig, ReachIK
    from hero.planning.collision import CollisionWorld
    from hero.planning.planner import PlannerConfig, ReferencePlanner
    from hero.robot.model import build_robot_spec
    from hero.sim import Plant, PlantConfig, SceneConfig, TableConfig
    from hero.sim.randomization import palm_bodies, robot_bodies, sample_randomization
    from hero.tasks.reach import make_estimators

    seed = episode_seed(cfg, iteration, episode)
    rng = np.random.default_rng(np.random.SeedSequence([seed]))
    spec = build_robot_spec()
    dr = RandomizationConfig.nominal() if rng.random() < cfg.nominal_fraction else cfg.randomization
    rand = sample_randomization(dr, rng, robot_bodies(spec), {n: float(spec.body(n).mass) for n in palm_bodies()})
    table_height = round(float(rng.uniform(*cfg.table_heights)), 3)
    n_cand = 2 * MAX_TARGET_TRIES * cfg.goals_per_episode
    cands = sample_reach_targets(
        table_heights=(table_height,),
        per_height=n_cand,
        seed=seed,
        max_candidates=n_cand,
    )
    order = rng.permutation(len(cands))
    table = TableConfig(height=table_height, edge_x=cands[order[0]].table_edge_x)
    plant = Plant(
        PlantConfig(
            scene=SceneConfig(tables=(table,), builders=(rand,)),
            control_delay_steps=rand.control_delay_steps,
            push=rand.push,
            seed=int(rng.integers(1 << 31)),
        )
    )
    kin = Kinematics(_robot_model())
    ee_est, odometry = make_estimators(plant, "analytical", "leg_fk", kin)
    student = _OnnxStudent(student_path) if student_path else None
    tracker = DaggerTracker(
        plant,
        make_teacher(cfg.teacher),
        student,
        cfg.beta_at(iteration) if student else 1.0,
        rng,
        cfg.action_noise,
        cfg.noise_correlation,
    )
    loop = HeroLoop(
        plant,
        tracker,
        ee_est,
        odometry,
        ReachIK(kin, IkConfig()),
        ReferencePlanner(CollisionWorld(tables=(table,)), PlannerConfig()),
        LoopConfig(),
    )
    goal_errors: list[tuple[float, float]] = []
    fell = False
    refused = 0
    k = 0
    for _goal in range(cfg.goals_per_episode):
        started = None
        while k < len(order) and started is None:
            t = cands[order[k]]
            k += 1
            try:
                loop.start(t.T_heading_palm, t.hand)
                started = t
            except HeroError:
                refused += 1
        if started is None:
            break
        hold = int(round(rng.uniform(*cfg.hold_seconds) / plant.control_dt))
        n_steps = len(loop.trajectory) + hold
        last = max(1, min(hold, int(round(1.0 / plant.control_dt))))
        errs = []
        for i in range(n_steps):
            loop.step()
            if episode_failed(plant):
                fell = True
                break
            if i >= n_steps - last:
                errs.append(pose_error(plant.privileged.palm_pose(started.hand), started.T_heading_palm))
        if fell:
            break
        goal_errors.append(tuple(np.mean(errs, axis=0)) if errs else (np.nan, np.nan))
    n = len(tracker.frames)
    return {
        "frames": np.asarray(tracker.frames, dtype=np.float32).reshape(n, FRAME_DIM),
        "labels": np.asarray(tracker.labels, dtype=np.float32).reshape(n, ACTION_DIM),
        "student_actions": np.asarray(tracker.student_actions, dtype=np.float32).reshape(n, ACTION_DIM),
        "teacher_executed": np.asarray(tracker.teacher_executed, dtype=bool),
        "goal_errors": np.asarray(goal_errors, dtype=np.float64).reshape(-1, 2),
        "fell": np.array(fell),
        "refused_targets": np.array(refused),
        "control_delay_steps": np.array(rand.control_delay_steps),
        "palm_mass_kg": np.array([m for _, m in rand.palm_mass]),
        "pushed": np.array(rand.push is not None),
        "table_height": np.array(table_height),
    }


def episode_path(out: Path, iteration: int, episode: int) -> Path:
    return out / "data" / f"iter_{iteration:02d}" / f"ep_{episode:05d}.npz"


def _work(args: tuple[DaggerConfig, int, int, str | None, str]) -> int:
    cfg, iteration, episode, student, out = args
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    arrays = rollout_episode(cfg, iteration, episode, student)
    path = episode_path(Path(out), iteration, episode)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp.npz")
    np.savez_compressed(tmp, **arrays)
    os.replace(tmp, path)  # atomic: an episode file is either complete or absent
    return episode


def _init_worker() -> None:
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)


def run_rollouts(cfg: DaggerConfig, out: Path, iteration: int, student: str | None, progress: bool = True) -> None:
    """Every missing episode of one iteration, on ``cfg.workers`` processes."""
    from tqdm import tqdm

    todo = [e for e in range(cfg.episodes) if not episode_path(out, iteration, e).exists()]
    bar = tqdm(
        total=cfg.episodes,
        initial=cfg.episodes - len(todo),
        desc=f"DAgger {iteration} rollouts",
        unit="episode",
        file=sys.stderr,
        disable=not progress,
    )
    jobs = [(cfg, iteration, e, student, str(out)) for e in todo]
    if cfg.workers <= 1:
        _init_worker()
        for job in jobs:
            _work(job)
            bar.update()
    else:
        import multiprocessing as mp

        with mp.get_context("spawn").Pool(cfg.workers, initializer=_init_worker) as pool:
            for _ in pool.imap_unordered(_work, jobs):
                bar.update()
    bar.close()


# ---------------------------------------------------------------------------------------------- the dataset
@dataclass
class Dataset:
    """Every recorded step of the iterations so far, frames stored once, histories gathered by index."""

    frames: np.ndarray  # (N + 1, FRAME_DIM), row 0 = the zero padding
    labels: np.ndarray  # (N, 29)
    history: np.ndarray  # (N, 5) rows of ``frames`` per history slot, oldest first
    validation: np.ndarray  # (N,) bool
    iteration: np.ndarray  # (N,) int

    def __len__(self) -> int:
        return len(self.labels)

    def inputs(self, idx: np.ndarray) -> np.ndarray:
        return self.frames[self.history[idx]].reshape(len(idx), HISTORY_LENGTH * FRAME_DIM)


def load_dataset(out: Path, iterations: int, episodes: int = VALIDATION_EVERY) -> Dataset:
    """The episodes of the first ``iterations`` iterations; every ``min(20, episodes)``-th one (by its index within
    its iteration) is the validation split."""
    every = max(2, min(VALIDATION_EVERY, episodes))
    frames, labels, lengths, val, its = [], [], [], [], []
    for i in range(iterations):
        for p in sorted((out / "data" / f"iter_{i:02d}").glob("ep_*.npz")):
            with np.load(p) as z:
                n = len(z["labels"])
                if n == 0:
                    continue
                frames.append(z["frames"])
                labels.append(z["labels"])
            lengths.append(n)
            e = int(p.stem.split("_")[1])
            val.append(np.full(n, e % every == every - 1))
            its.append(np.full(n, i))
    if not labels:
        raise InvalidInputError(f"{out} has no recorded DAgger steps")
    f = np.concatenate([np.zeros((1, FRAME_DIM), np.float32)] + frames)
    return Dataset(
        frames=f,
        labels=np.concatenate(labels),
        history=history_index(np.array(lengths)),
        validation=np.concatenate(val),
        iteration=np.concatenate(its),
    )


def normalization(ds: Dataset, skip_mask: np.ndarray) -> tuple[np.ndarray, ...]:
    """Input mean/std per frame value (tiled over the history; the zero padding left out) and the scale of what
    each output's head predicts: the action (mean, std), or with the skip its change from the previous action (0,
    1.4826 · median |change|, a robust scale: the changes are small at a hold and large in transients, and the
    loss must resolve the small ones)."""
    f = ds.frames[1:]
    mean, std = f.mean(axis=0), f.std(axis=0)
    obs_mean, obs_std = np.tile(mean, HISTORY_LENGTH), np.tile(std, HISTORY_LENGTH)
    y = ds.labels.astype(np.float64)
    act_mean, act_std = y.mean(axis=0), y.std(axis=0)
    change = y - ds.frames[ds.history[:, -1]][:, :ACTION_DIM]  # the newest frame's actions term
    skip = np.asarray(skip_mask) > 0
    act_mean[skip] = 0.0
    act_std[skip] = np.maximum(1.4826 * np.median(np.abs(change[:, skip]), axis=0), 1e-4)
    return obs_mean, obs_std, act_mean, act_std


def hold_mask(ds: Dataset, idx: np.ndarray) -> np.ndarray:
    """Steps whose reference arm joints did not move since the previous frame (a hold)."""
    from hero.control.policy_contract import term_slices

    s = term_slices()["ref_upper_dof_pos"]
    now, prev = ds.frames[ds.history[idx, -1]][:, s], ds.frames[ds.history[idx, -2]][:, s]
    return np.all(np.abs(now - prev) < 1e-7, axis=1) & (ds.history[idx, -2] > 0)


# ---------------------------------------------------------------------------------------------- training
def train_student(
    cfg: DaggerConfig, ds: Dataset, model, updates: int, progress=None, seed: int = 0, report_every: int = 100
) -> list[dict]:
    """AdamW on the Huber loss of the heads' normalised outputs, cosine learning rate over ``updates`` gradient
    steps; every ``report_every`` steps a record: train and validation loss, validation RMSE of the joint targets
    (rad) over all steps and over the holds."""
    import torch

    from hero.control.policy_contract import action_scale

    torch.manual_seed(seed)
    gen = np.random.default_rng(seed)
    train_idx, val_idx = np.flatnonzero(~ds.validation), np.flatnonzero(ds.validation)
    if len(train_idx) == 0:
        train_idx = val_idx
    val_hold = hold_mask(ds, val_idx) if len(val_idx) else np.zeros(0, bool)
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.learning_rate, weight_decay=cfg.weight_decay)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(1, updates), eta_min=cfg.learning_rate * 0.02)
    scale = torch.as_tensor(action_scale(), dtype=torch.float32)
    records: list[dict] = []

    def loss_of(idx: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        x = torch.from_numpy(ds.inputs(idx))
        y = torch.from_numpy(ds.labels[idx])
        target = (y - model.base(x)) / model.action_std
        pred = model.heads(x)
        loss = torch.nn.functional.huber_loss(pred, target, delta=cfg.huber_delta)
        err = (pred - target) * model.action_std * scale  # rad of joint target
        return loss, err

    def evaluate(step: int, train_loss: float) -> None:
        model.eval()
        rec: dict = {"update": step, "train_loss": train_loss}
        if len(val_idx):
            with torch.no_grad():
                vl, sq, sq_hold, n = 0.0, torch.zeros(ACTION_DIM), torch.zeros(ACTION_DIM), 0
                for b in range(0, len(val_idx), 16384):
                    idx = val_idx[b : b + 16384]
                    loss, err = loss_of(idx)
                    vl += float(loss) * len(idx)
                    sq += (err**2).sum(dim=0)
                    sq_hold += (err[torch.from_numpy(val_hold[b : b + 16384])] ** 2).sum(dim=0)
                    n += len(idx)
            rec["val_loss"] = vl / n
            for key, acc, m in (("val_rmse_rad", sq, n), ("val_hold_rmse_rad", sq_hold, int(val_hold.sum()))):
                rms = torch.sqrt(acc / max(m, 1))
                rec[key] = {
                    "legs": float(rms[:12].mean()),
                    "waist": float(rms[12:15].mean()),
                    "arms": float(rms[15:].mean()),
                }
        records.append(rec)
        if progress is not None:
            progress(rec)
        model.train()

    model.train()
    total, count, perm, pos = 0.0, 0, gen.permutation(train_idx), 0
    for step in range(1, updates + 1):
        if pos + cfg.batch_size > len(perm):
            perm, pos = gen.permutation(train_idx), 0
        idx = np.sort(perm[pos : pos + cfg.batch_size])
        pos += cfg.batch_size
        loss, _ = loss_of(idx)
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        opt.step()
        sched.step()
        total += float(loss.detach()) * len(idx)
        count += len(idx)
        if step % report_every == 0 or step == updates:
            evaluate(step, total / max(count, 1))
            total, count = 0.0, 0
    model.eval()
    return records


# ---------------------------------------------------------------------------------------------- the run
def write_metadata(out: Path, cfg: DaggerConfig, command: str) -> None:
    """Record the run; refuse a folder holding a run with another configuration."""
    path = out / "metadata.json"
    meta = {"format": FORMAT_VERSION, "config": _jsonable(cfg), "command": command}
    if path.exists():
        old = json.loads(path.read_text())
        if old.get("format") != FORMAT_VERSION or old.get("config") != meta["config"]:
            raise InvalidInputError(
                f"{out} holds a DAgger run with another configuration; use a new --out folder "
                "or the same options to resume"
            )
        meta["command"] = old.get("command", command)
    path.write_text(json.dumps(meta, indent=2) + "\n")


def _jsonable(cfg) -> dict:
    from hero.bench.report import to_jsonable

    return to_jsonable(asdict(cfg))


def _episode_stats(out: Path, iteration: int) -> dict:
    files = sorted((out / "data" / f"iter_{iteration:02d}").glob("ep_*.npz"))
    steps = falls = 0
    errs, disagreement, teacher = [], [], []
    for p in files:
        with np.load(p) as z:
            steps += len(z["labels"])
            falls += int(z["fell"])
            errs += [e for e in z["goal_errors"] if np.all(np.isfinite(e))]
            s = z["student_actions"]
            ok = np.all(np.isfinite(s), axis=1)
            if ok.any():
                disagreement.append(np.abs(s[ok] - z["labels"][ok]).mean())
            teacher.append(z["teacher_executed"].mean() if len(z["teacher_executed"]) else 1.0)
    errs = np.array(errs).reshape(-1, 2)
    return {
        "episodes": len(files),
        "steps": steps,
        "falls": falls,
        "goals_held": len(errs),
        "median_goal_error_cm": float(100 * np.median(errs[:, 0])) if len(errs) else None,
        "median_goal_error_deg": float(np.rad2deg(np.median(errs[:, 1]))) if len(errs) else None,
        "p90_goal_error_cm": float(100 * np.percentile(errs[:, 0], 90)) if len(errs) else None,
        "teacher_step_fraction": float(np.mean(teacher)) if teacher else None,
        "student_teacher_mean_abs_action_gap": float(np.mean(disagreement)) if disagreement else None,
    }


def run_dagger(cfg: DaggerConfig, out: Path, command: str = "", progress: bool = True) -> Path:
    """All iterations (resumable); returns the final ``policy.onnx``."""
    import shutil

    import torch
    from tqdm import tqdm

    from hero.train.export import export_onnx, load_checkpoint, save_checkpoint
    from hero.train.policy_network import DualActor, NetworkConfig

    torch.set_num_threads(max(1, min(cfg.workers, os.cpu_count() or 1)))
    out.mkdir(parents=True, exist_ok=True)
    write_metadata(out, cfg, command)
    hist_path = out / "history.json"
    history = json.loads(hist_path.read_text()) if hist_path.exists() else {"iterations": [], "wall_seconds": {}}
    wall = history.setdefault("wall_seconds", {})
    model = None
    student_onnx: str | None = None
    for it in range(cfg.iterations):
        ck = out / f"iter_{it:02d}" / "student.pt"
        t0 = time.perf_counter()
        run_rollouts(cfg, out, it, student_onnx, progress)
        wall[f"rollouts_{it:02d}"] = wall.get(f"rollouts_{it:02d}", 0.0) + time.perf_counter() - t0
        if ck.exists():
            model, _ = load_checkpoint(ck)
        else:
            t0 = time.perf_counter()
            ds = load_dataset(out, it + 1, cfg.episodes)
            if model is None:
                model = DualActor(NetworkConfig(action_skip=cfg.action_skip))
                model.set_normalization(*normalization(ds, model.cfg.skip_mask()))
            updates = cfg.updates_at(it)
            every = max(1, min(100, updates))
            bar = tqdm(
                total=updates,
                desc=f"DAgger {it} training ({len(ds):,} steps)",
                unit="update",
                file=sys.stderr,
                disable=not progress,
            )

            def show(rec: dict, _bar=bar) -> None:
                hold = rec.get("val_hold_rmse_rad", {})
                _bar.set_postfix(
                    val=f"{rec.get('val_loss', float('nan')):.4f}",
                    hold_arms_mrad=f"{1e3 * hold.get('arms', float('nan')):.2f}",
                    hold_legs_mrad=f"{1e3 * hold.get('legs', float('nan')):.2f}",
                )
                _bar.update(rec["update"] - _bar.n)

            records = train_student(cfg, ds, model, updates, show, seed=cfg.seed * 1000 + it, report_every=every)
            bar.close()
            stats = _episode_stats(out, it)
            training = {
                "iteration": it,
                "dataset_steps": len(ds),
                "beta": cfg.beta_at(it) if it else 1.0,
                "updates": records,
                "rollouts": stats,
            }
            save_checkpoint(ck, model, training)
            export_onnx(model, ck.parent, {"iteration": it, "dataset_steps": len(ds)})
            history["iterations"] = [r for r in history["iterations"] if r["iteration"] != it] + [training]
            wall[f"training_{it:02d}"] = wall.get(f"training_{it:02d}", 0.0) + time.perf_counter() - t0
            hist_path.write_text(json.dumps(history, indent=2) + "\n")
        student_onnx = str(ck.parent / "policy.onnx")
    last = out / f"iter_{cfg.iterations - 1:02d}"
    ds_steps = sum(r["rollouts"]["steps"] for r in history["iterations"])
    history["dataset_steps"] = ds_steps
    history["command"] = json.loads((out / "metadata.json").read_text())["command"]
    history["wall_seconds_total"] = float(sum(wall.values()))
    hist_path.write_text(json.dumps(history, indent=2) + "\n")
    training = {
        "route": "A: DAgger from the model-based controller",
        "teacher": cfg.teacher,
        "command": history["command"],
        "iterations": cfg.iterations,
        "dataset_steps": ds_steps,
        "wall_seconds": history["wall_seconds_total"],
    }
    model, _ = load_checkpoint(last / "student.pt")
    export_onnx(model, out, training)
    shutil.copyfile(last / "student.pt", out / "student.pt")
    plot_curves(history, out / "curves.png")
    return out / "policy.onnx"


def plot_curves(history: dict, png: Path) -> None:
    """Training and validation loss over the iterations' updates; the rollouts' held palm error and falls."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    its = sorted(history["iterations"], key=lambda r: r["iteration"])
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 3.8))
    x0 = 0
    for r in its:
        ep = r["updates"]
        xs = x0 + np.array([e["update"] for e in ep])
        ax1.semilogy(xs, [e["train_loss"] for e in ep], color="C0", label="train" if r["iteration"] == 0 else None)
        if ep and "val_loss" in ep[0]:
            ax1.semilogy(
                xs, [e["val_loss"] for e in ep], color="C1", label="validation" if r["iteration"] == 0 else None
            )
        ax1.axvline(x0, color="0.85", lw=0.8)
        x0 += ep[-1]["update"] if ep else 0
    ax1.set_xlabel("gradient update (grey lines: a DAgger iteration starts)")
    ax1.set_ylabel("Huber loss (normalised actions)")
    ax1.legend(fontsize=8)
    k = [r["iteration"] for r in its]
    err = [r["rollouts"].get("median_goal_error_cm") or np.nan for r in its]
    p90 = [r["rollouts"].get("p90_goal_error_cm") or np.nan for r in its]
    ax2.semilogy(k, err, "o-", label="median held palm error (cm)")
    ax2.semilogy(k, p90, "s--", label="p90 held palm error (cm)")
    ax2b = ax2.twinx()
    ax2b.bar(k, [r["rollouts"]["falls"] / max(1, r["rollouts"]["episodes"]) for r in its], alpha=0.2, color="C3")
    ax2b.set_ylabel("falls per episode", color="C3")
    ax2.set_xlabel("DAgger iteration (rollouts of the student trained after the previous one; 0: the teacher)")
    ax2.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    fig.savefig(png, dpi=120)
    plt.close(fig)
