"""Trackers by name, for the CLI and the benchmarks."""

from __future__ import annotations

from hero.control.tracker import Tracker
from hero.errors import InvalidInputError

TRACKERS = ("wbc", "pd", "policy", "wbc_plain")


def make_tracker(name: str) -> Tracker:
    """A fresh tracker: ``wbc`` (model-based whole-body controller with limit-aware ΔE steps), ``pd`` (the paper's
    PD baseline), ``policy`` (the learned π_t: the shipped ONNX policy, or ``$HERO_POLICY``), or ``wbc_plain`` (the
    WBC with the plain ΔE step: ``WBCConfig.limit_aware_correction`` off)."""
    if name in ("wbc", "wbc_plain"):
        from hero.control.wbc import WBCConfig, WholeBodyController

        return WholeBodyController(WBCConfig(limit_aware_correction=name == "wbc"))
    if name == "pd":
        from hero.control.pd import PDTracker

        return PDTracker()
    if name == "policy":
        from hero.control.policy import PolicyTracker

        return PolicyTracker()
    raise InvalidInputError(f"unknown controller {name!r}; choose one of {TRACKERS}")
