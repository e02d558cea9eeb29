"""Trackers by name, for the CLI and the benchmarks."""

from __future__ import annotations

from hero.control.tracker import Tracker
from hero.errors import InvalidInputError

TRACKERS = ("wbc", "pd", "wbc_plain")


def make_tracker(name: str) -> Tracker:
    """A fresh tracker: ``wbc`` (model-based whole-body controller), ``pd`` (the paper's PD baseline), or
    ``wbc_plain`` (the WBC with the plain ΔE step, no limit awareness: ``WBCConfig.limit_aware_correction``)."""
    if name in ("wbc", "wbc_plain"):
        from hero.control.wbc import WBCConfig, WholeBodyController

        return WholeBodyController(WBCConfig(limit_aware_correction=name == "wbc"))
    if name == "pd":
        from hero.control.pd import PDTracker

        return PDTracker()
    raise InvalidInputError(f"unknown controller {name!r}; choose one of {TRACKERS}")
