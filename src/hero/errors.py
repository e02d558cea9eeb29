"""Exceptions shared by every part of HERO.

User-facing errors derive from :class:`HeroError`; the CLI prints their message and exits non-zero
without a traceback.
"""


class HeroError(Exception):
    """Base class for every error HERO raises on purpose."""


class InvalidInputError(HeroError, ValueError):
    """A target, option or file given by the user is malformed or out of range."""


class UnreachableTargetError(HeroError):
    """No IK solution meets the tolerance; carries the best residual found."""

    def __init__(self, message: str, translation_residual_m: float, rotation_residual_rad: float):
        super().__init__(message)
        self.translation_residual_m = float(translation_residual_m)
        self.rotation_residual_rad = float(rotation_residual_rad)


class PlanningError(HeroError):
    """No collision-free, limit-respecting reference trajectory could be found."""


class ModelNotFoundError(HeroError, FileNotFoundError):
    """The robot model file could not be located."""


class PerceptionError(HeroError):
    """A perception stage could not produce its output from the image it was given."""


class NoMatchError(PerceptionError):
    """No object in view matches the language query well enough; carries the best score seen."""

    def __init__(self, message: str, best_score: float | None = None, best_label: str | None = None):
        super().__init__(message)
        self.best_score = best_score
        self.best_label = best_label


class NoGraspError(PerceptionError):
    """No grasp survived proposal and selection for the detected object."""


class MissingEnvironmentError(HeroError):
    """An optional software environment a command needs (e.g. the mjlab one for PPO) is not installed."""


class RobotConnectionError(HeroError):
    """The robot (or the simulator server) does not answer: no state on its topics, no reply to a request."""


class BringUpError(HeroError):
    """The robot's state does not allow a safe start (stale, not finite, far from standing, not released)."""


class SafetyTripError(HeroError):
    """The safety supervisor tripped and put the robot in damping; carries the trip."""

    def __init__(self, message: str, trip=None):
        super().__init__(message)
        self.trip = trip
