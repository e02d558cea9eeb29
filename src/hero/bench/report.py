"""Human- and machine-readable benchmark outputs: the reach table in Markdown beside the paper's rows, and JSON.

Numbers appear in report units (cm, deg, rad); the inputs are :func:`hero.bench.metrics.aggregate` dicts.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import tempfile
from collections.abc import Mapping
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np

from hero.bench.paper_numbers import PAPER_TABLE2_SIM

DASH = "–"
_HEADER = (
    "| source | method | trans. (cm) | orient. (deg) | joint (rad) | trans. p50/p80/p90 (cm) "
    "| fail-free trans. (cm) / orient. (deg) | open loop hold trans. (cm) / orient. (deg) | S7.5 | S5 | C3 "
    "| fail (closed / open) | n |"
)


def _num(x: Any, digits: int) -> str:
    return DASH if x is None or not math.isfinite(float(x)) else f"{float(x):.{digits}f}"


def _mean_std(stats: Mapping[str, Any] | None, digits: int) -> str:
    if not stats or not stats.get("n", 1) or not math.isfinite(float(stats.get("mean", math.nan))):
        return DASH
    return f"{_num(stats['mean'], digits)} ± {_num(stats['std'], digits)}"


def _percentiles(stats: Mapping[str, Any] | None, digits: int) -> str:
    if not stats or not stats.get("n", 1):
        return DASH
    return "/".join(_num(stats.get(k), digits) for k in ("p50", "p80", "p90"))


def _rate(r: Mapping[str, Any] | None) -> str:
    if not r or not r.get("n"):
        return DASH
    lo, hi = r["ci95"]
    return f"{100 * r['rate']:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}] ({r['k']}/{r['n']})"


def _count(res: Mapping[str, Any]) -> str:
    n = int(res.get("n", 0))
    expected = int(res.get("n_expected", n))
    missing = int(res.get("n_missing", expected - n))
    text = f"{n}/{expected}"
    return f"{text} (**{missing} missing**)" if missing > 0 else text


def _pair(block: Mapping[str, Any] | None) -> str:
    """``trans / orient`` means of an error block (``aggregate``'s ``fail_free`` / ``hold``)."""
    if not block or not block.get("n"):
        return DASH
    return f"{_num(block['translation_cm'].get('mean'), 2)} / {_num(block['rotation_deg'].get('mean'), 2)}"


def _fails(res: Mapping[str, Any]) -> str:
    def one(r: Mapping[str, Any] | None) -> str:
        return DASH if not r or not r.get("n") else f"{r['k']}/{r['n']}"

    return f"{one(res.get('fall_rate'))} / {one(res.get('hold_fall_rate'))}"


def _ours_row(name: str, res: Mapping[str, Any]) -> str:
    cells = [
        "ours",
        name,
        _mean_std(res.get("translation_cm"), 2),
        _mean_std(res.get("rotation_deg"), 2),
        _mean_std(res.get("joint_rad"), 3),
        _percentiles(res.get("translation_cm"), 2),
        _pair(res.get("fail_free")),
        _pair(res.get("hold")),
        _rate(res.get("S7.5")),
        _rate(res.get("S5")),
        _rate(res.get("C3")),
        _fails(res),
        _count(res),
    ]
    return "| " + " | ".join(cells) + " |"


def _paper_row(name: str, row: Mapping[str, Any], label: str) -> str:
    def ms(key: str, digits: int) -> str:
        v = row.get(key)
        return DASH if v is None else f"{v[0]:.{digits}f} ± {v[1]:.{digits}f}"

    cells = [label, name, ms("translation_cm", 2), ms("rotation_deg", 2), ms("joint_rad", 2)]
    cells += [DASH] * (_HEADER.count("|") - 1 - len(cells))
    return "| " + " | ".join(cells) + " |"


def reach_table_markdown(
    results: Mapping[str, Mapping[str, Any]],
    paper: Mapping[str, Mapping[str, Any]] = PAPER_TABLE2_SIM,
    paper_label: str = "paper Tab. 2",
    pair: Mapping[str, str] | None = None,
) -> str:
    """A Markdown table: one row per method/ablation of ours (``aggregate`` dicts), then the paper's rows; a paper
    row named in ``pair`` (ours → paper) stands right below our row it pairs with instead.

    Rates show the percentage, the Wilson 95 % interval and k/n; the last column shows how many targets ran
    out of how many the protocol asked for, and flags missed targets.
    """
    lines = [_HEADER, _separator()]
    pair = {k: v for k, v in (pair or {}).items() if k in results and v in paper}
    for name, res in results.items():
        lines.append(_ours_row(name, res))
        if name in pair:
            lines.append(_paper_row(pair[name], paper[pair[name]], paper_label))
    lines += [_paper_row(name, row, paper_label) for name, row in paper.items() if name not in pair.values()]
    missing = {name: int(r.get("n_missing", 0)) for name, r in results.items() if int(r.get("n_missing", 0)) > 0}
    notes = [
        "",
        "Errors are the active palm's window means (the closed loop's final window; the hold window for an open-loop "
        "run) over every target, and over the fail-free ones in their own column; the open-loop hold column is the "
        "same row's run without replanning. S7.5 / S5 (open loop) and C3 (closed loop) count every target, failed "
        "and missing ones as failures; the fail column counts failed targets of the closed and the open-loop run.",
    ]
    if missing:
        notes.append("Missed targets: " + ", ".join(f"{k}: {v}" for k, v in missing.items()) + ".")
    return "\n".join(lines + notes) + "\n"


def _separator() -> str:
    return "|" + "---|" * (_HEADER.count("|") - 1)


def to_jsonable(obj: Any) -> Any:
    """Plain JSON types from numpy scalars/arrays, enums, dataclasses, paths and mappings; NaN/inf → null."""
    if isinstance(obj, Enum):
        return to_jsonable(obj.value)
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, str):
        return obj
    if obj is None:
        return None
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, Mapping):
        return {str(to_jsonable(k)) if not isinstance(k, str) else k: to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, set, frozenset)):
        return [to_jsonable(v) for v in obj]
    raise TypeError(f"cannot write {type(obj).__name__} as JSON")


def write_json(path: str | os.PathLike, obj: Any) -> Path:
    """Write ``obj`` as indented JSON (numpy-aware, strict: no NaN tokens); parents are created; atomic."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(to_jsonable(obj), indent=2, allow_nan=False)
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text + "\n")
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return p


def read_episode_records(path: str | os.PathLike) -> dict[str, dict[str, Any]]:
    """The records of a resumable benchmark's JSONL file by their ``key`` (later lines win); {} if absent."""
    path = Path(path)
    done: dict[str, dict[str, Any]] = {}
    if path.exists():
        for line in path.read_text().splitlines():
            if line.strip():
                rec = json.loads(line)
                done[rec["key"]] = rec
    return done
