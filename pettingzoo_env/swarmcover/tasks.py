"""The benchmark's task suite: named, versioned scenarios with disjoint train and test seeds.

A :class:`Task` fixes everything an evaluation depends on except the policy: the scenario
(config overrides for :func:`swarmcover.coverage_v0.parallel_env`), the number of drones, the
episode horizon, and two seed sets. Policies may be tuned on any **train** seed; they are
scored on the task's fixed **test** seeds, which no train seed can equal:

* train seeds: ``range(0, TRAIN_SEED_END)`` = 0 … 999 999 999 (every seed people use by habit,
  and ``reset(seed=s)`` of a vector env with ``s + num_envs`` below 10⁹);
* test seeds: ``TEST_SEED_BASE + k`` for ``k < n_test_seeds`` (10⁹, 10⁹ + 1, …).

The seed of an episode fixes the bandwidth field (the start formation is the same for all), so
a test seed is an unseen map of the network.

>>> from swarmcover import tasks
>>> tasks.names(tier="easy")
['paper-n3', 'paper-n4']
>>> env = tasks.make("paper-n3", split="test")
>>> obs, infos = env.reset()          # the first test seed; the next reset takes the second
>>> env.episode_seed == tasks.seeds("paper-n3", "test")[0]
True

Adding a task (a map, drone failures, wind) is one :class:`Task` entry in :data:`TASKS`; a new
scenario field it needs must exist in ``swarmcover.config`` first. Changing an existing task's
scenario or seeds means a new ``version``: results are keyed by :attr:`Task.id`
(``paper-n3-v1``), so old numbers are never compared with new ones by accident.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Mapping

import numpy as np
from gymnasium.utils import EzPickle

from .config import resolve_config
from .coverage_v0 import CoverageEnv
from .errors import ArgumentError

#: First seed that is not a train seed; train seeds are ``range(0, TRAIN_SEED_END)``.
TRAIN_SEED_END = 1_000_000_000
#: Test seed k of every task is ``TEST_SEED_BASE + k``.
TEST_SEED_BASE = TRAIN_SEED_END
#: Difficulty groups, easiest first.
TIERS = ("easy", "standard", "hard")
SPLITS = ("train", "test")


@dataclass(frozen=True)
class Task:
    """One benchmark task. Frozen: a task never changes under a given :attr:`id`.

    ``overrides`` are keyword arguments of :func:`swarmcover.coverage_v0.parallel_env` on top of
    ``n_drones`` and ``max_cycles`` (scenario fields by name, or ``config=`` a dict/file).
    """

    name: str
    version: int
    tier: str
    description: str
    n_drones: int
    max_cycles: int = 20_000
    overrides: Mapping[str, Any] = field(default_factory=dict, hash=False)
    n_test_seeds: int = 10

    def __post_init__(self) -> None:
        # Read-only view, so a task's scenario cannot be edited through the registry.
        object.__setattr__(self, "overrides", MappingProxyType(dict(self.overrides)))
        if self.tier not in TIERS:
            raise ArgumentError(f"task {self.name!r}: tier must be one of {TIERS}, got {self.tier!r}", name="tier")
        if self.n_test_seeds < 2:
            raise ArgumentError(f"task {self.name!r}: n_test_seeds must be >= 2 for a confidence interval", name="n_test_seeds")

    def __reduce__(self):
        # The read-only mapping does not pickle; rebuild from the plain fields.
        fields = (self.name, self.version, self.tier, self.description, self.n_drones, self.max_cycles)
        return (Task, (*fields, dict(self.overrides), self.n_test_seeds))

    @property
    def id(self) -> str:
        """``<name>-v<version>``: the key results are stored under."""
        return f"{self.name}-v{self.version}"

    @property
    def train_seeds(self) -> range:
        return range(0, TRAIN_SEED_END)

    @property
    def test_seeds(self) -> tuple[int, ...]:
        return tuple(TEST_SEED_BASE + k for k in range(self.n_test_seeds))

    def env_kwargs(self, **extra: Any) -> dict[str, Any]:
        """Keyword arguments of ``parallel_env`` for this task (``extra``: e.g. ``render_mode``)."""
        return {"n_drones": self.n_drones, "max_cycles": self.max_cycles, **self.overrides, **extra}

    def config(self) -> dict[str, Any]:
        """The task's full, engine-validated scenario config as a nested dict."""
        return json.loads(resolve_config(**self.env_kwargs()))


def _paper_task(n_drones: int, tier: str) -> Task:
    return Task(
        name=f"paper-n{n_drones}",
        version=1,
        tier=tier,
        description=f"the paper's scenario with {n_drones} drones: 100 m × 100 m, i.i.d. U(500, 5000) kbit/s "
        "on 10 m cells, 99 % coverage target",
        n_drones=n_drones,
    )


def _map_task(scenario: str, n_drones: int, tier: str, description: str) -> Task:
    return _scenario_task(scenario, scenario, n_drones, tier, f"{description}; {n_drones} drones, the paper's bandwidth "
                          "and 99 % target over the coverable area")


def _scenario_task(name: str, scenario: str, n_drones: int, tier: str, description: str) -> Task:
    """Task ``<name>-n<N>`` on shipped scenario ``scenario``; ``description`` is its full text."""
    return Task(
        name=f"{name}-n{n_drones}",
        version=1,
        tier=tier,
        description=description,
        n_drones=n_drones,
        overrides={"scenario": scenario},
    )


#: The suite. Tiers of the paper tasks: the score's stitch and safety terms get harder with N
#: (more pairs to keep apart, a larger overlap graph to keep connected; the reference spends
#: 28 s with a pair under 2·R_safe at N = 3 and 108 s at N = 8).
TASKS: tuple[Task, ...] = (
    _paper_task(3, "easy"),
    _paper_task(4, "easy"),
    _paper_task(6, "standard"),
    _paper_task(8, "hard"),
    _paper_task(10, "hard"),
    # Maps (swarmcover.scenarios). Tiers: a map is at least as hard as the paper's area for the
    # same N (an outline to follow, ground to skip); campus and procedural add zones to keep
    # out of (buildings above the drone's altitude, no-fly blocks) and procedural a new layout
    # per seed, which no fixed plan can memorise.
    _map_task("l_field", 4, "standard", "an L-shaped field (120 m × 40 m plus 60 m × 60 m)"),
    _map_task("lake", 4, "standard", "120 m × 120 m around a lake that needs no coverage, with an island that does"),
    _map_task("corridor", 4, "standard", "160 m × 60 m cut by two no-fly walls with one 8 m passage each"),
    _map_task("campus", 6, "hard", "150 m × 120 m with buildings of 8, 11, 14 and 18 m and a no-fly substation"),
    _map_task("procedural", 6, "hard", "a new layout per seed: 6 convex keep-out zones (half of them buildings of "
              "5–20 m) on the paper's 100 m × 100 m area"),
    # Realism (issue 10). The cellular field makes bandwidth depend on altitude (a real trade-off
    # for H(b)); the gusty wind needs drones fast enough to hold against it and measured (noisy)
    # positions, so the separation margin is harder to keep.
    _scenario_task("cellular", "cellular", 6, "standard", "the paper's area under a 3GPP cellular uplink "
                   "(3 UMa stations placed from the seed; bandwidth depends on x, y and altitude); 6 drones, 99 % target"),
    _scenario_task("failures", "failures", 6, "hard", "the paper's area with six drones of which follower 2 fails "
                   "at t = 300 s; the other five must finish the mission; 99 % target"),
    _scenario_task("wind4", "gusty", 6, "hard", "the paper's area in a 4 m/s wind with gusts (σ 1 m/s) and GPS error "
                   "(σ 0.5 m), drones with ten times the paper's horizontal input bounds; 6 drones, 99 % target"),
)

_REGISTRY: dict[str, Task] = {}


def register(task: Task) -> Task:
    """Adds ``task`` to the registry (its name must be new); returns it."""
    if not isinstance(task, Task):
        raise ArgumentError(f"task must be a swarmcover.tasks.Task, got {type(task).__name__}", name="task")
    if task.name in _REGISTRY:
        raise ArgumentError(f"a task named {task.name!r} is already registered", name="task")
    _REGISTRY[task.name] = task
    return task


for _t in TASKS:
    register(_t)


def get(name: str | Task) -> Task:
    """The task called ``name`` (a name ``paper-n3``, an id ``paper-n3-v1``, or a Task)."""
    if isinstance(name, Task):
        return name
    if not isinstance(name, str):
        raise ArgumentError(f"task name must be a string or a Task, got {type(name).__name__}", name="name")
    task = _REGISTRY.get(name)
    if task is None:
        task = next((t for t in _REGISTRY.values() if t.id == name), None)
    if task is None:
        raise ArgumentError(f"unknown task {name!r}; valid names: {', '.join(_REGISTRY)}", name="name")
    return task


def names(tier: str | None = None) -> list[str]:
    """Registered task names (in registry order), only those of ``tier`` if given."""
    if tier is not None and tier not in TIERS:
        raise ArgumentError(f"unknown tier {tier!r}; valid tiers: {', '.join(TIERS)}", name="tier")
    return [t.name for t in _REGISTRY.values() if tier is None or t.tier == tier]


def _check_split(split: str) -> str:
    if split not in SPLITS:
        raise ArgumentError(f"unknown split {split!r}; valid splits: {', '.join(SPLITS)}", name="split")
    return split


def seeds(name: str | Task, split: str) -> range | tuple[int, ...]:
    """The task's seeds of ``split``: ``range(0, 10⁹)`` for train, a fixed tuple for test."""
    task = get(name)
    return task.train_seeds if _check_split(split) == "train" else task.test_seeds


def describe(name: str | Task) -> dict[str, Any]:
    """Everything that defines the task, JSON-safe (for result files and the leaderboard)."""
    t = get(name)
    return {
        "name": t.name,
        "version": t.version,
        "id": t.id,
        "tier": t.tier,
        "description": t.description,
        "n_drones": t.n_drones,
        "max_cycles": t.max_cycles,
        "overrides": dict(t.overrides),
        "train_seeds": [t.train_seeds.start, t.train_seeds.stop],
        "test_seeds": list(t.test_seeds),
        "env_kwargs": t.env_kwargs(),
    }


class TaskEnv(CoverageEnv):
    """The task's :class:`CoverageEnv`, held to one split's seeds.

    * ``reset(seed=s)``: ``s`` must belong to the split (else :class:`ArgumentError` ``seed``);
    * ``reset()``: on ``test``, the next test seed in order (cycling); on ``train``, a seed
      drawn from the train range by a stream seeded by the last explicit seed (OS entropy if
      none), so a seedless training loop can never reach a test seed.

    ``episode_seed`` is the seed of the current episode; ``task`` and ``split`` say where it is from.
    """

    def __init__(self, name: str | Task = "paper-n3", split: str = "train", render_mode: str | None = None):
        task, split = get(name), _check_split(split)
        super().__init__(**task.env_kwargs(render_mode=render_mode))
        # Pickle by name when registered (small, and the registry is the truth); else the Task.
        EzPickle.__init__(self, task.name if task is _REGISTRY.get(task.name) else task, split, render_mode)
        self.task = task
        self.split = split
        self.episode_seed: int | None = None
        self._next_test = 0
        self._train_stream: np.random.Generator | None = None

    def reset(self, seed: int | None = None, options: dict | None = None):
        self.episode_seed = self._episode_seed(seed)
        return super().reset(seed=self.episode_seed, options=options)

    def _episode_seed(self, seed: int | None) -> int:
        if seed is not None:
            return self._checked(int(seed))
        if self.split == "test":
            seed = self.task.test_seeds[self._next_test % self.task.n_test_seeds]
            self._next_test += 1
            return seed
        if self._train_stream is None:
            self._train_stream = np.random.default_rng()
        return int(self._train_stream.integers(0, TRAIN_SEED_END))

    def _checked(self, seed: int) -> int:
        allowed = self.task.test_seeds if self.split == "test" else self.task.train_seeds
        if seed not in allowed:
            shown = f"{allowed[0]} … {allowed[-1]}"
            raise ArgumentError(f"seed {seed} is not a {self.split} seed of task {self.task.name!r} ({shown})", name="seed")
        if self.split == "train":
            self._train_stream = np.random.default_rng(seed)
        return seed


def make(name: str | Task, split: str = "train", **render_kw: Any) -> TaskEnv:
    """The task's ParallelEnv on ``split``; ``render_kw`` is ``render_mode=...`` only.

    Scenario keywords are refused (``ArgumentError`` naming them): a task is fixed. To train on
    a variant (say a coarser raster), build it explicitly from
    ``parallel_env(**task.env_kwargs(raster_cell_m=0.5))`` and evaluate on ``make(name, "test")``.
    """
    unknown = sorted(set(render_kw) - {"render_mode"})
    if unknown:
        raise ArgumentError(f"make() takes render_mode only, got {', '.join(unknown)}; a task's scenario is fixed", name=unknown[0])
    return TaskEnv(name, split, **render_kw)


def markdown_table() -> str:
    """The registered tasks as a Markdown table (``docs/benchmark.md`` holds a copy, tested)."""
    lines = [
        "| task | version | tier | N | horizon s | overrides | test seeds | description |",
        "|---|---:|---|---:|---:|---|---|---|",
    ]
    for t in _REGISTRY.values():
        horizon_s = t.max_cycles * t.config()["dt_s"]
        over = ", ".join(f"`{k}={v!r}`" for k, v in t.overrides.items()) or "–"
        seeds_txt = f"{t.test_seeds[0]} … {t.test_seeds[-1]} ({t.n_test_seeds})"
        lines.append(
            f"| `{t.name}` | {t.version} | {t.tier} | {t.n_drones} | {horizon_s:.0f} | {over} | {seeds_txt} | {t.description} |"
        )
    return "\n".join(lines) + "\n"


__all__ = [
    "Task",
    "TaskEnv",
    "TASKS",
    "TIERS",
    "SPLITS",
    "TRAIN_SEED_END",
    "TEST_SEED_BASE",
    "register",
    "get",
    "names",
    "seeds",
    "describe",
    "make",
    "markdown_table",
]
