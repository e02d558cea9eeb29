"""Trackers by name, for the CLI and the benchmarks."""

from __future__ import annotations

from hero.control.tracker import Tracker
from hero.errors import InvalidInputError

TRACKERS = ("wbc", "pd")


def make_tracker(name: str) -> Tracker:
    """A fresh tracker: ``wbc`` (model-based whole-body controller) or ``pd`` (the paper's PD baseline)."""
    if name == "wbc":
        from hero.control.wbc import WholeBodyController

        return WholeBodyController()
    if name == "pd":
        from hero.control.pd import PDTracker

        return PDTracker()
    raise InvalidInputError(f"unknown controller {name!r}; choose one of {TRACKERS}")
