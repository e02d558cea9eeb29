"""Trackers by name, for the CLI and the benchmarks."""

from __future__ import annotations

from hero.control.tracker import Tracker
from hero.errors import InvalidInputError

TRACKERS = ("wbc", "pd", "wbc_limits", "policy")


def make_tracker(name: str) -> Tracker:
    """A fresh tracker: ``wbc`` (model-based whole-body controller), ``pd`` (the paper's PD baseline),
    ``wbc_limits`` (ours, not yet the default: the WBC with ``WBCConfig.limit_aware_correction``), or ``policy``
    (the learned π_t: the shipped ONNX policy, or ``$HERO_POLICY``)."""
    if name in ("wbc", "wbc_limits"):
        from hero.control.wbc import WBCConfig, WholeBodyController

        return WholeBodyController(WBCConfig(limit_aware_correction=name == "wbc_limits"))
    if name == "pd":
        from hero.control.pd import PDTracker

        return PDTracker()
    if name == "policy":
        from hero.control.policy import PolicyTracker

        return PolicyTracker()
    raise InvalidInputError(f"unknown controller {name!r}; choose one of {TRACKERS}")
