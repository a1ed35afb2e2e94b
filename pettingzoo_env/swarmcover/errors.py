"""swarmcover's exceptions.

Every error the engine raises maps to one class here (variant by variant, see
``rust/python/src/errors.rs``); each also derives from the builtin you would expect, so
``except ValueError`` keeps working.

====================  =================  ==========================================
class                 also a             raised for
====================  =================  ==========================================
``ConfigError``       ``ValueError``     an invalid/unknown config field (``.field``)
``ActionError``       ``ValueError``     a bad action (``.agent``, ``.agent_index``)
``StateError``        ``RuntimeError``   step before reset / after the episode ended
``ArgumentError``     ``ValueError``     a wrongly sized or typed argument, a seed or
                                         count that is not a strict integer in
                                         range, a batch above the memory limit
                                         (``.name``)
``ControlError``      ``ValueError``     the reference controller rejected its input
                                         (``.kind``: ``"config"``, ``"world"``, ``"problem"``)
``PlanError``         ``ControlError``   the planner finds no cover for the map (no
                                         footprint at z_min fits its free space) or
                                         the map is too large for its grids
                                         (``.kind = "plan"``)
====================  =================  ==========================================

A call that raises one of these leaves the object as it was (README "Reliability").
"""

from __future__ import annotations


class SwarmcoverError(Exception):
    """Base class of all swarmcover errors."""


class ConfigError(SwarmcoverError, ValueError):
    """An invalid scenario configuration; ``field`` is the dotted field path."""

    field: str | None = None

    def __init__(self, message: str, field: str | None = None):
        super().__init__(message)
        if field is not None:
            self.field = field


class ActionError(SwarmcoverError, ValueError):
    """An unusable action; ``agent`` names the agent (``agent_index`` is its index)."""

    agent: str | None = None
    agent_index: int | None = None

    def __init__(self, message: str, agent: str | None = None):
        super().__init__(message)
        if agent is not None:
            self.agent = agent


class StateError(SwarmcoverError, RuntimeError):
    """A call that does not fit the episode's state (e.g. ``step`` before ``reset``)."""


class ArgumentError(SwarmcoverError, ValueError):
    """A wrongly sized, typed or out-of-range argument (or a batch too large for the memory
    limit); ``name`` names it."""

    name: str | None = None

    def __init__(self, message: str, name: str | None = None):
        super().__init__(message)
        if name is not None:
            self.name = name


class ControlError(SwarmcoverError, ValueError):
    """An error of the reference controller (``swarmcover-control``); ``kind`` says which input:

    * ``"config"``: a scenario the engine accepts but the controller cannot run;
    * ``"world"``: the world passed to ``act`` does not fit (swarm size, not reset);
    * ``"problem"``: an NMPC problem with inconsistent or non-finite data.

    A config the engine itself rejects still raises :class:`ConfigError`.
    """

    kind: str | None = None

    def __init__(self, message: str, kind: str | None = None):
        super().__init__(message)
        if kind is not None:
            self.kind = kind


class PlanError(ControlError):
    """The reference controller's planner finds no cover for the map (``kind = "plan"``): the free
    space, less half a footprint at z_min from the outline and every no-fly zone, is empty.
    Raised when the controller is built (or, on
    procedural maps, at the first ``act`` of an episode whose drawn zones leave no cover)."""

    kind: str | None = "plan"


__all__ = ["SwarmcoverError", "ConfigError", "ActionError", "StateError", "ArgumentError", "ControlError", "PlanError"]
