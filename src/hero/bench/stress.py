"""`hero bench reach --stress N`: N random reachable targets in a row on one standing robot.

Checks robustness: no fall and no NaN over a long sequence of whole-body reaches
without resetting the simulation. Progress is appended to ``stress.jsonl`` as it goes.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from hero.bench.report import write_json
from hero.bench.targets import sample_reach_targets
from hero.errors import HeroError
from hero.geometry import pose_error
from hero.tasks.reach import ReachConfig, ReachEpisode

SECONDS_PER_TARGET = 6.0  # s of closed loop per target before the next one starts


def run_stress(n: int, out: Path, seed: int = 0, command: str = "", controller: str = "wbc") -> int:
    from tqdm import tqdm

    out.mkdir(parents=True, exist_ok=True)
    # no table: targets of all three benchmark heights follow each other on one robot
    episode = ReachEpisode(ReachConfig(controller=controller, table_height=None, seed=seed))
    per_height = 2 * ((n + 5) // 6)
    targets = sample_reach_targets(per_height=per_height, seed=seed, max_candidates=per_height)
    order = np.random.default_rng(seed).permutation(len(targets))[:n]
    plant, loop = episode.plant, episode.loop
    truth = plant.privileged
    T_world_heading = truth.heading_frame()  # the targets are in the heading frame of the start
    steps = int(round(SECONDS_PER_TARGET / plant.control_dt))
    fell = nan = False
    refused = 0
    errors = []
    with (out / "stress.jsonl").open("w") as f, tqdm(total=n, desc="stress", unit="target", file=sys.stderr) as bar:
        for k, idx in enumerate(order):
            t = targets[idx]
            try:
                loop.start(t.T_heading_palm, t.hand)
            except HeroError as exc:
                refused += 1
                f.write(json.dumps({"k": k, "target": t.name, "refused": str(exc)}) + "\n")
                bar.update()
                continue
            for _ in range(steps):
                st = loop.step()
                if not (np.all(np.isfinite(st.command.q_target)) and np.all(np.isfinite(st.command.tau_ff))):
                    nan = True
                if truth.fell():
                    fell = True
                    break
            te, re = pose_error(truth.palm_pose(t.hand), T_world_heading @ t.T_heading_palm)
            errors.append(te)
            f.write(
                json.dumps(
                    {
                        "k": k,
                        "target": t.name,
                        "translation_error_cm": 100 * te,
                        "rotation_error_deg": float(np.rad2deg(re)),
                        "time": plant.time,
                    }
                )
                + "\n"
            )
            f.flush()
            bar.update()
            if fell or nan:
                break
    summary = {
        "command": command,
        "targets": n,
        "completed": len(errors),
        "refused": refused,
        "fell": fell,
        "nan": nan,
        "simulated_seconds": plant.time,
        "translation_error_cm": {
            "mean": 100 * float(np.mean(errors)) if errors else None,
            "p90": 100 * float(np.percentile(errors, 90)) if errors else None,
        },
    }
    write_json(out / "summary.json", summary)
    plot_stress(out / "stress.jsonl", out / "stress.png")
    print(
        f"{len(errors)}/{n} targets reached in a row ({refused} refused), fell: {fell}, NaN: {nan}, "
        f"mean error {summary['translation_error_cm']['mean']} cm; wrote {out}/summary.json"
    )
    return 0 if not (fell or nan) else 1


def plot_stress(jsonl: Path, png: Path) -> None:
    """Final palm error of each target in the sequence (log scale), refused targets marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    recs = [json.loads(line) for line in jsonl.read_text().splitlines() if line.strip()]
    done = [(r["k"], r["translation_error_cm"]) for r in recs if "translation_error_cm" in r]
    refused = [r["k"] for r in recs if "refused" in r]
    fig, ax = plt.subplots(figsize=(8, 3))
    if done:
        k, e = zip(*done)
        ax.semilogy(k, np.maximum(e, 1e-3), ".", ms=3, label="reached: palm error after 6 s")
    if refused:
        ax.plot(refused, np.full(len(refused), 1e-3 * 2), "x", color="C3", ms=4, label="refused (IK / planner)")
    ax.set_xlabel("target in the sequence")
    ax.set_ylabel("translation error (cm)")
    ax.legend(fontsize=8)
    ax.set_title(f"{len(done)} reached, {len(refused)} refused, one robot, no reset")
    fig.tight_layout()
    fig.savefig(png, dpi=120)
    plt.close(fig)
