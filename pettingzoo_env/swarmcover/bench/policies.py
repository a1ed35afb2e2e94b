"""Policies by name: the registry behind ``--policy`` and :func:`make_policy`, and the seeded
random-waypoint baseline :class:`RandomPolicy`."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from ..coverage_v0 import CoverageEnv
from .baselines import frontier, iid_random

__all__ = ["POLICIES", "SCHEMES", "RandomPolicy", "make_policy", "policy_label", "policy_scheme", "register_policy",
           "register_policy_scheme"]


class RandomPolicy:
    """A seeded random baseline: every drone keeps a random velocity for a random while.

    I.i.d. uniform actions every 0.1 s step average out to almost no motion (a random walk with
    0.1 m steps), which says nothing about the environment. This baseline instead draws, per
    drone, a uniformly random normalised velocity in [−1, 1]³ and holds it for a duration drawn
    uniformly from ``[hold_min_steps, hold_max_steps]`` steps (default 2–20 s), then draws again
    — a "random waypoint"-like wander that is bandwidth-blind and formation-blind.

    Deterministic: ``seed`` fixes the whole action sequence.
    """

    def __init__(self, env: CoverageEnv, seed: int | None = None, hold_min_steps: int = 20, hold_max_steps: int = 200):
        if not 1 <= hold_min_steps <= hold_max_steps:
            raise ValueError(f"need 1 <= hold_min_steps <= hold_max_steps, got {hold_min_steps}, {hold_max_steps}")
        self.agents = list(env.possible_agents)
        self.hold_min_steps = int(hold_min_steps)
        self.hold_max_steps = int(hold_max_steps)
        self.reset(seed)

    def reset(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)
        n = len(self.agents)
        self._action = np.zeros((n, 3), dtype=np.float32)
        self._left = np.zeros(n, dtype=np.int64)
        self._redraws = 0

    def act(self, observations: Mapping[str, Any]) -> dict[str, np.ndarray]:
        due = np.flatnonzero(self._left <= 0)
        if due.size:
            self._action[due] = self.rng.uniform(-1.0, 1.0, (due.size, 3)).astype(np.float32)
            self._left[due] = self.rng.integers(self.hold_min_steps, self.hold_max_steps + 1, due.size)
            self._redraws += int(due.size)
        self._left -= 1
        return {a: self._action[i].copy() for i, a in enumerate(self.agents) if a in observations}

    @property
    def stats(self) -> dict[str, Any]:
        return {"redraws": self._redraws}


def _reference_factory(variant: str) -> Callable[..., Any]:
    def factory(env: CoverageEnv, seed: int | None = None) -> Any:
        try:
            from ..reference import ReferencePolicy
        except ImportError as e:
            raise RuntimeError(
                f"policy {variant!r} needs swarmcover.ReferencePolicy, which this build does not provide ({e})"
            ) from e
        return ReferencePolicy(env, variant=variant)

    factory.__doc__ = f"swarmcover.ReferencePolicy(env, variant={variant!r})"
    return factory


#: Policy factories by name: ``factory(env, seed) -> policy``.
POLICIES: dict[str, Callable[..., Any]] = {
    "reference": _reference_factory("reference"),
    "blind": _reference_factory("blind"),
    "random": lambda env, seed=None: RandomPolicy(env, seed=seed),
    "frontier": frontier,
    "iid_random": iid_random,
}


def register_policy(name: str, factory: Callable[..., Any]) -> None:
    """Makes ``factory(env, seed) -> policy`` available to :func:`make_policy` as ``name``."""
    if not name or "," in name:
        raise ValueError(f"policy name must be non-empty and contain no comma, got {name!r}")
    POLICIES[name] = factory


def _ppo_scheme(path: str) -> Callable[..., Any]:
    from .baselines import checked_ppo_factory

    return checked_ppo_factory(path)


def _benchmarl_scheme(path: str) -> Callable[..., Any]:
    from .baselines import checked_benchmarl_factory

    return checked_benchmarl_factory(path)


def _rllib_scheme(path: str) -> Callable[..., Any]:
    from ..rllib_policy import rllib_factory

    return rllib_factory(path)


#: Policy schemes by prefix: ``maker(arg) -> factory`` for specs ``SCHEME:ARG`` (a learned model
#: at a path). The factory is picklable, its ``__name__`` is the label results are stored under.
SCHEMES: dict[str, Callable[[str], Callable[..., Any]]] = {"ppo": _ppo_scheme, "benchmarl": _benchmarl_scheme,
                                                          "rllib": _rllib_scheme}


def register_policy_scheme(scheme: str, maker: Callable[[str], Callable[..., Any]]) -> None:
    """Makes ``SCHEME:ARG`` a policy for ``evaluate`` and :func:`make_policy`: ``maker(ARG)``
    returns a picklable factory ``f(env, seed) -> policy`` whose ``__name__`` is its label.
    A factory with ``payload()`` and ``shipped(payload)`` is sent to Ray workers once."""
    if not scheme.isidentifier():
        raise ValueError(f"policy scheme must be an identifier, got {scheme!r}")
    SCHEMES[scheme] = maker


def policy_scheme(spec: str) -> Callable[..., Any] | None:
    """The factory of ``SCHEME:ARG`` for a registered scheme, else None (a bad ARG raises the
    scheme's :class:`~swarmcover.ArgumentError`)."""
    scheme, sep, arg = spec.partition(":")
    if not sep or scheme not in SCHEMES:
        return None
    return SCHEMES[scheme](arg)


def make_policy(name: str | Callable[..., Any], env: CoverageEnv, seed: int | None = None) -> Any:
    """A policy for ``env``: a registered name or a factory ``f(env, seed)`` / ``f(env)``.

    ``"reference"`` and ``"blind"`` are ``swarmcover.ReferencePolicy(env, variant=name)``;
    ``"random"`` is :class:`RandomPolicy` seeded with ``seed``; ``"frontier"`` and
    ``"iid_random"`` are the baselines of :mod:`swarmcover.bench.baselines`; ``"SCHEME:ARG"`` a
    registered scheme's model (:func:`register_policy_scheme`). The result must have
    ``act(observations)``.
    """
    if isinstance(name, str):
        factory = POLICIES.get(name) or policy_scheme(name)
        if factory is None:
            raise ValueError(f"unknown policy {name!r}; known: {', '.join(sorted(POLICIES))} "
                             f"and {', '.join(f'{s}:PATH' for s in sorted(SCHEMES))}")
    elif callable(name):
        factory = name
    else:
        raise TypeError(f"policy must be a name or a callable, got {type(name).__name__}")
    try:
        policy = factory(env, seed)
    except TypeError:
        if isinstance(name, str):
            raise
        policy = factory(env)
    if not callable(getattr(policy, "act", None)):
        raise TypeError(f"policy {policy_label(name)!r} has no act(observations) method")
    return policy


def policy_label(name: str | Callable[..., Any]) -> str:
    """The name a policy is reported under."""
    if isinstance(name, str):
        return name
    return getattr(name, "__name__", type(name).__name__)
