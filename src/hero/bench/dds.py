"""`hero bench dds`: the G1's DDS link over loopback, a reach over DDS against the same reach in process, and the
fault suite (hero.deploy.faults).

1. Link (``--minutes``): a :class:`RealG1` — its wire process publishing LowCmd_ at 500 Hz, its controller sending
   at 50 Hz — against an echo process that answers every LowCmd_ with a LowState_ carrying the command's counter
   (``reserve[1]``). Measured in the wire process: the publisher's period jitter (its write times) and the
   LowCmd_ → LowState_ round trip (write → arrival of the first state echoing it); lost commands at the echo. A
   stale-state trip (the echo silent for three control periods) is recorded, re-armed, and the test goes on.
2. Reach: ``hero sim-server --lockstep`` and the HERO loop over DDS (``wbc``, leg odometry, the bring-up without
   ramps so both start from the plant's reset) against ``ReachEpisode`` in process with the same target, seconds
   and seed; also the lock-step round trip per control step (send → acknowledged state, one control period of
   physics included).
3. Faults: ``hero sim-server`` in real time and every fault of the suite ``--fault-repeats`` times.

Targets (deployment): round trip p99 ≤ 2 ms, publisher jitter p99 ≤ 0.5 ms, 0 lost commands; the reach within
0.2 cm of the in-process one; every fault in damping within one control period.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import platform
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hero.errors import InvalidInputError, RobotConnectionError, SafetyTripError

TARGET_RTT_P99_MS = 2.0
TARGET_JITTER_P99_MS = 0.5
TARGET_REACH_CM = 0.2
PUBLISH_DT = 0.002
REACH_TARGET = (0.40, -0.20, 0.85)  # tasks.reach.ReachConfig's default target


@dataclass(frozen=True)
class DdsBenchConfig:
    minutes: float = 10.0
    quick: bool = False
    reach_seconds: float = 8.0
    fault_repeats: int = 10
    domain: int | None = None  # None: a free loopback domain (hero.deploy.dds.claim_loopback_domain)
    out: str = "runs/bench_dds"
    rt_priority: int | None = None  # SCHED_FIFO for the wire processes and the echo (None: normal priority)

    def __post_init__(self) -> None:
        if not 0.02 <= self.minutes <= 120:
            raise InvalidInputError(f"minutes must lie in [0.02, 120], got {self.minutes}")
        if not 1.0 <= self.reach_seconds <= 60:
            raise InvalidInputError(f"reach seconds must lie in [1, 60], got {self.reach_seconds}")
        if not 0 <= self.fault_repeats <= 100:
            raise InvalidInputError(f"fault repeats must lie in [0, 100], got {self.fault_repeats}")
        if self.domain is not None and not 2 <= self.domain <= 230:
            raise InvalidInputError(f"domain must lie in [2, 230], got {self.domain}")
        if self.rt_priority is not None and not 1 <= self.rt_priority <= 99:
            raise InvalidInputError(f"rt_priority must lie in [1, 99], got {self.rt_priority}")

    @property
    def link_seconds(self) -> float:
        return 5.0 if self.quick else 60.0 * self.minutes


def _percentiles(x: np.ndarray) -> dict:
    if x.size == 0:
        return {"n": 0}
    return {
        "n": int(x.size),
        "median": float(np.median(x)),
        "p99": float(np.percentile(x, 99)),
        "max": float(np.max(x)),
    }


# ---------------------------------------------------------------------------------------------- 1. link
def _echo_main(dds, conn, rt_priority: int | None = None) -> None:
    """Answer every LowCmd_ with a LowState_ echoing its counter (and a keep-alive state every 10 ms)."""
    from cyclonedds.core import InstanceState, ReadCondition, SampleState, ViewState, WaitSet
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from cyclonedds.util import duration

    from hero.deploy.cdr import encode_signed, received_crc_ok
    from hero.deploy.dds import TOPIC_LOWCMD, TOPIC_LOWSTATE, participant, qos_history, write_bytes
    from hero.deploy.messages import LowCmd_, LowState_
    from hero.deploy.wire import set_realtime_priority
    from hero.robot import g1

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    set_realtime_priority(rt_priority)
    dp = participant(dds)
    reader = DataReader(dp, Topic(dp, TOPIC_LOWCMD, LowCmd_), qos=qos_history(64))
    writer = DataWriter(dp, Topic(dp, TOPIC_LOWSTATE, LowState_))
    ws = WaitSet(dp)
    ws.attach(ReadCondition(reader, SampleState.Any | ViewState.Any | InstanceState.Any))
    state = LowState_(mode_machine=5)
    for i, q in enumerate(g1.default_body_pose()):
        state.motor_state[i].q = float(q)
    received = lost = bad = 0
    last: int | None = None
    last_pub = 0.0
    t0 = time.monotonic()
    conn.send("ready")
    while not conn.poll():
        ws.wait(duration(milliseconds=10))
        got = False
        for m in reader.take(N=64):
            if not isinstance(m, LowCmd_):
                continue
            received += 1
            if not received_crc_ok(m):
                bad += 1
            c = int(m.reserve[1])
            if last is not None and c > last + 1:
                lost += c - last - 1
            last = c if last is None else max(last, c)
            got = True
        now = time.monotonic()
        if got or now - last_pub > 0.01:
            state.tick = int((now - t0) * 1000) & 0xFFFFFFFF
            state.reserve[1] = last or 0
            write_bytes(writer, encode_signed(state))
            last_pub = now
    time.sleep(0.2)  # what is still in flight
    for m in reader.take(N=256):
        received += isinstance(m, LowCmd_)
    conn.send({"received": received, "gaps": lost, "crc_bad": bad})


def run_link(dds, seconds: float, progress=None, rt_priority: int | None = None) -> dict:
    from hero.deploy.real_g1 import RealG1, RealG1Config
    from hero.robot import g1
    from hero.robot.interface import JointCommand

    ctx = mp.get_context("spawn")
    conn, child = ctx.Pipe()
    echo = ctx.Process(target=_echo_main, args=(dds, child, rt_priority), name="hero-bench-echo", daemon=True)
    echo.start()
    if not conn.poll(60) or conn.recv() != "ready":
        raise RobotConnectionError("the echo process did not start")
    robot = RealG1(RealG1Config(dds=dds, rt_priority=rt_priority))
    try:
        robot.wait_for_state(10.0)
        hold = JointCommand(q_target=g1.default_body_pose())
        n = round(seconds / robot.control_dt)
        t_start = time.monotonic()
        trips = []
        for k in range(n):
            try:
                robot.send(hold)
            except SafetyTripError as exc:  # the echo fell silent for 3 control periods: noted, re-armed, on
                trips.append({"at_s": round(time.monotonic() - t_start, 3), "trip": str(exc.trip)})
                robot.rearm()
            if progress is not None and k % 50 == 0:
                progress(k / n)
        wall = time.monotonic() - t_start
        time.sleep(0.1)
        writes = robot.link.write_times()
        arrivals = list(zip(*robot.link.arrivals(), strict=True))
        overruns, control_overruns = robot.link.overruns, robot.stats.control_overruns
    finally:
        robot.close()
        conn.send("stop")
        echo_counts = conn.recv() if conn.poll(10) else {}
        echo.join(timeout=5)
    periods = np.diff(writes)
    jitter = np.abs(periods - PUBLISH_DT)
    rtt = []
    seen = 0
    for t, c in arrivals:  # the first state echoing each new counter; counter c is the c-th write
        if c > seen:
            if c <= len(writes):
                rtt.append(t - writes[c - 1])
            seen = c
    rtt = np.array(rtt)
    return {
        "seconds": wall,
        "writes": int(len(writes)),
        "rate_hz": float(len(writes) / wall) if wall else 0.0,
        "period_ms": _percentiles(periods * 1e3),
        "jitter_ms": _percentiles(jitter * 1e3),
        "round_trip_ms": _percentiles(rtt * 1e3),
        "publisher_overruns": overruns,
        "control_overruns": control_overruns,
        "echo": echo_counts,
        # holes in the counter sequence at the echo, and commands written but never received at all
        "lost": (
            int(echo_counts.get("gaps", 0)) + max(0, len(writes) - int(echo_counts.get("received", 0)))
            if echo_counts
            else None
        ),
        "trips": trips,
        "rt_priority": rt_priority,
    }


# ---------------------------------------------------------------------------------------------- servers
class ServerProcess:
    """`hero sim-server` as a child process (stopped with SIGINT)."""

    def __init__(self, args: list[str], log_path: Path):
        self.log = log_path.open("w")
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "hero.cli.main", "sim-server", *args],
            stdout=self.log,
            stderr=subprocess.STDOUT,
            env=env,
        )

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.log.close()

    def __enter__(self) -> ServerProcess:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


# ---------------------------------------------------------------------------------------------- 2. reach
def run_reach_comparison(dds, seconds: float, out: Path, progress=None) -> dict:
    from hero.bench.reach import summarise_episode
    from hero.deploy.bringup import BringUpConfig
    from hero.deploy.reach import judge_reach, run_reach
    from hero.deploy.real_g1 import RealG1Config
    from hero.tasks.reach import ReachConfig, ReachEpisode

    cfg = ReachConfig(position=REACH_TARGET, seconds=seconds, odometry="leg_fk", controller="wbc")
    truth = out / "reach_truth.jsonl"
    with ServerProcess(
        ["--lockstep", "--domain", str(dds.domain), "--network-interface", dds.interface, "--truth-log", str(truth)],
        out / "reach_server.log",
    ):
        t0 = time.monotonic()
        rec = run_reach(
            cfg,
            RealG1Config(dds=dds, lockstep=True),
            BringUpConfig(ramp_seconds=0.0, hold_seconds=0.0, return_seconds=0.0, state_timeout=120.0),
            progress,
        )
        dds_wall = time.monotonic() - t0
    dds_log = judge_reach(cfg, rec, truth)
    t0 = time.monotonic()
    local = ReachEpisode(cfg).run()
    local_wall = time.monotonic() - t0
    step = 100.0 * np.linalg.norm(dds_log.palm_world - local.palm_world[: len(dds_log.palm_world)], axis=1)
    s_dds, s_local = summarise_episode(dds_log), summarise_episode(local)
    return {
        "target": list(REACH_TARGET),
        "seconds": seconds,
        "controller": "wbc",
        "odometry": "leg_fk",
        "final_palm_difference_cm": float(step[-1]),
        "max_palm_difference_cm": float(step.max()),
        "dds": {k: s_dds[k] for k in ("translation_error_cm", "rotation_error_deg", "fell", "reached")},
        "in_process": {k: s_local[k] for k in ("translation_error_cm", "rotation_error_deg", "fell", "reached")},
        "dds_wall_s": dds_wall,
        "in_process_wall_s": local_wall,
        "steps": int(len(step)),
    }


def run_lockstep_round_trip(dds, steps: int, out: Path) -> dict:
    """One lock-step control period (send → acknowledged state, 10 physics steps included), against the lock-step
    server in the empty scene, the robot damping."""
    from hero.deploy.real_g1 import RealG1, RealG1Config

    with ServerProcess(
        ["--lockstep", "--scene", "empty", "--domain", str(dds.domain), "--network-interface", dds.interface],
        out / "lockstep_server.log",
    ):
        robot = RealG1(RealG1Config(dds=dds, lockstep=True))
        times = []
        try:
            robot.wait_for_state(120.0)
            robot.damp()
            for _ in range(steps):
                t = time.monotonic()
                robot.hold(robot.control_dt)
                times.append(time.monotonic() - t)
        finally:
            robot.close()
    return {"step_round_trip_ms": _percentiles(np.array(times) * 1e3)}


# ---------------------------------------------------------------------------------------------- 3. faults
def run_faults(dds, repeats: int, out: Path, progress=None, rt_priority: int | None = None) -> dict:
    from hero.deploy.faults import SimControl, run_suite, summarise
    from hero.deploy.real_g1 import RealG1, RealG1Config

    with ServerProcess(
        ["--scene", "empty", "--domain", str(dds.domain), "--network-interface", dds.interface],
        out / "faults_server.log",
    ):
        control = SimControl(dds)
        robot = RealG1(RealG1Config(dds=dds, rt_priority=rt_priority))
        try:
            robot.wait_for_state(120.0)
            control.wait_matched()
            results = run_suite(robot, control, repeats, progress)
        finally:
            robot.close()
    summary = summarise(results)
    summary["injections_detail"] = [
        {
            "fault": r.fault,
            "reason": r.reason,
            "latency_ms": None if r.latency is None else r.latency * 1e3,
            "caught": r.caught,
        }
        for r in results
    ]
    return summary


# ---------------------------------------------------------------------------------------------- all
def run_dds_bench(cfg: DdsBenchConfig, command: str, log=print) -> dict:
    from hero.deploy.dds import DdsConfig

    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    from hero.deploy.dds import claim_loopback_domain

    dds = DdsConfig(domain=cfg.domain or claim_loopback_domain(), interface="lo")
    res: dict = {
        "command": command,
        "quick": cfg.quick,
        "domain": dds.domain,
        "interface": dds.interface,
        "machine": {
            "cpus": os.cpu_count(),
            "platform": platform.platform(),
            "python": platform.python_version(),
            "load_average_start": list(os.getloadavg()),
        },
    }
    log(f"link: {cfg.link_seconds:.0f} s of 500 Hz LowCmd against the echo process")
    with _bar(cfg.link_seconds, "link", "s") as bar:
        res["link"] = run_link(
            dds, cfg.link_seconds, lambda f: bar.update(f * cfg.link_seconds - bar.n), rt_priority=cfg.rt_priority
        )
    log("lock-step round trip")
    res["lockstep"] = run_lockstep_round_trip(dds, 100 if cfg.quick else 500, out)
    seconds = 4.0 if cfg.quick else cfg.reach_seconds
    log(f"reach over DDS vs in process ({seconds:.0f} s)")
    res["reach"] = run_reach_comparison(dds, seconds, out)
    repeats = 1 if cfg.quick else cfg.fault_repeats
    if repeats:
        log(f"fault suite: {repeats} × 5 injections")
        with _bar(5 * repeats, "faults", "injections") as bar:
            res["faults"] = run_faults(dds, repeats, out, lambda k, n: bar.update(k - bar.n), cfg.rt_priority)
    res["machine"]["load_average_end"] = list(os.getloadavg())
    res["targets"] = targets(res)
    from hero.bench.report import write_json

    write_json(out / "results.json", res)
    (out / "report.md").write_text(report_markdown(res))
    return res


def _bar(total: float, desc: str, unit: str):
    from tqdm import tqdm

    return tqdm(
        total=total,
        desc=f"bench dds: {desc}",
        unit=unit,
        file=sys.stderr,
        mininterval=1.0,
        bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} {unit} {elapsed}<{remaining}",
    )


def targets(res: dict) -> dict:
    link, reach = res["link"], res["reach"]
    t = {
        "round_trip_p99_ms": {"value": link["round_trip_ms"].get("p99"), "target": TARGET_RTT_P99_MS},
        "jitter_p99_ms": {"value": link["jitter_ms"].get("p99"), "target": TARGET_JITTER_P99_MS},
        "lost_commands": {"value": link["lost"], "target": 0},
        "reach_difference_cm": {"value": reach["final_palm_difference_cm"], "target": TARGET_REACH_CM},
    }
    if "faults" in res:
        t["faults_caught"] = {"value": res["faults"]["caught_fraction"], "target": 1.0}
    for k, v in t.items():
        val = v["value"]
        v["met"] = val is not None and (val >= v["target"] if k == "faults_caught" else val <= v["target"])
    return t


def report_markdown(res: dict) -> str:
    link, reach, m = res["link"], res["reach"], res["machine"]
    lines = [
        "# DDS benchmark",
        "",
        f"Command: `{res['command']}`",
        "",
        f"Machine: {m['cpus']} CPUs, {m['platform']}, Python {m['python']}; load average "
        f"{m['load_average_start'][0]:.1f} at the start, {m['load_average_end'][0]:.1f} at the end. Loopback only "
        f"(domain {res['domain']}, interface {res['interface']}). Wire and echo processes "
        + (
            f"at SCHED_FIFO priority {res['link'].get('rt_priority')}."
            if res["link"].get("rt_priority")
            else "at normal priority."
        ),
        "",
        "| measure | value | target | met |",
        "|---|---|---|---|",
    ]
    names = {
        "round_trip_p99_ms": "LowCmd → LowState round trip p99 (ms)",
        "jitter_p99_ms": "500 Hz publisher period jitter p99 (ms)",
        "lost_commands": "lost LowCmd",
        "reach_difference_cm": "reach over DDS vs in process, final palm (cm)",
        "faults_caught": "faults in damping within one control period",
    }
    for k, v in res["targets"].items():
        val = v["value"]
        shown = "–" if val is None else (f"{100 * val:.0f} %" if k == "faults_caught" else f"{val:.3g}")
        target = "100 %" if k == "faults_caught" else f"≤ {v['target']}"
        lines.append(f"| {names[k]} | {shown} | {target} | {'yes' if v['met'] else '**no**'} |")
    rt, jt, pr = link["round_trip_ms"], link["jitter_ms"], link["period_ms"]
    lines += [
        "",
        "## Link",
        "",
        f"{link['seconds']:.0f} s, {link['writes']} LowCmd written ({link['rate_hz']:.1f} Hz); period median "
        f"{pr.get('median', float('nan')):.3f} ms, max {pr.get('max', float('nan')):.2f} ms; jitter median "
        f"{jt.get('median', float('nan')):.3f} ms, p99 {jt.get('p99', float('nan')):.3f} ms; round trip median "
        f"{rt.get('median', float('nan')):.3f} ms, p99 {rt.get('p99', float('nan')):.3f} ms, max "
        f"{rt.get('max', float('nan')):.2f} ms; publisher overruns {link['publisher_overruns']}; echo "
        f"{link['echo']}; {len(link['trips'])} safety trips (the echo silent for 3 control periods; re-armed)"
        + (": " + "; ".join(f"{t['at_s']:.0f} s {t['trip']}" for t in link["trips"][:5]) if link["trips"] else "")
        + ".",
        "",
    ]
    ls = res["lockstep"]["step_round_trip_ms"]
    if ls.get("n"):
        lines += [
            f"Lock-step control step (send → acknowledged state, 10 physics steps included): median "
            f"{ls['median']:.2f} ms, p99 {ls['p99']:.2f} ms over {ls['n']} steps.",
            "",
        ]
    lines += [
        "## Reach",
        "",
        f"wbc, target {reach['target']} (heading frame), {reach['seconds']:.0f} s, leg odometry: final palm "
        f"{reach['final_palm_difference_cm']:.4f} cm apart (max {reach['max_palm_difference_cm']:.4f} cm over "
        f"{reach['steps']} steps); final-second error over DDS {reach['dds']['translation_error_cm']:.3f} cm, "
        f"in process {reach['in_process']['translation_error_cm']:.3f} cm.",
        "",
    ]
    if "faults" in res:
        f = res["faults"]
        lines += [
            "## Faults",
            "",
            "| fault | injections | caught | trip reasons | latency median (ms) | max (ms) |",
            "|---|---|---|---|---|---|",
        ]
        for name, b in f["by_fault"].items():
            med = "–" if b["latency_ms_median"] is None else f"{b['latency_ms_median']:.1f}"
            mx = "–" if b["latency_ms_max"] is None else f"{b['latency_ms_max']:.1f}"
            lines.append(f"| {name} | {b['injections']} | {b['caught']} | {', '.join(b['reasons'])} | {med} | {mx} |")
        lines.append("")
    return "\n".join(lines) + "\n"
