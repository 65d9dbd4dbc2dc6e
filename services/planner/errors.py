"""Why a plan request was refused; ``str(exc)`` is the reason the service puts on …/error."""

from __future__ import annotations

from common.errors import Rejected


class PlanningError(Rejected):
    """Base of every planner refusal."""


class GoalOutsideMap(PlanningError):
    """The goal centre lies outside the map rectangle."""


class GoalInCollision(PlanningError):
    """The system footprint at the goal touches an (inflated) obstacle or the map border."""


class StartInCollision(PlanningError):
    """The system footprint at the start touches an (inflated) obstacle or the map border."""


class NoPathFound(PlanningError):
    """The search exhausted the reachable lattice (or its budget) without reaching the goal."""


class FootstepCollision(PlanningError):
    """A nominal footstep lands on an (inflated) obstacle."""
