"""The benchmark runner behind ``swarmcover bench``, reusable from scripts and evaluators.

One module per job, smallest first (everything is re-exported here):

* :mod:`.policies` — :func:`make_policy` turns a name (``"reference"``, ``"blind"``,
  ``"random"``, anything added with :func:`register_policy`) or a factory callable into a policy
  with ``act(observations) -> {agent: action}`` and, optionally, ``stats``;
  :func:`register_policy_scheme` adds ``SCHEME:PATH`` specs for learned models (``ppo:``,
  ``rllib:``);
  :class:`RandomPolicy` is the seeded random-waypoint baseline.
* :mod:`.baselines` — the scripted frontier follower (``"frontier"``), uniform i.i.d. actions
  (``"iid_random"``) and the saved-SB3-model adapter :class:`~.baselines.PPOFactory` used by
  ``swarmcover evaluate``, ``baselines/evaluate.py`` and ``benchmarks/score_check.py``.
* :mod:`.stats` — reads figures (Recovery share, solver fallbacks, the planner's reference
  point) from any policy's ``stats``.
* :mod:`.runner` — :func:`run_episode` plays one episode and returns a result dict (SPEC §4
  metrics, wall time, simulated seconds per wall second, the policy's stats and, with
  ``record=True``, the trajectories the figures need); :func:`run_suite` runs every
  (policy, N, seed) combination with a progress bar (:mod:`.progress`), on worker processes
  with ``jobs > 1`` (:mod:`.pool`) or as tasks on a Ray cluster with ``ray=ADDRESS``
  (:mod:`swarmcover.distributed`).
* :mod:`.tables` — the column definitions (shared with ``baselines/evaluate.py``),
  :func:`summarise` and :func:`format_table`.
* :mod:`.io` — :func:`results_document`, :func:`write_json_atomic`, :func:`write_text_atomic`.
* :mod:`.figures` — :func:`plot_trajectories` (Figs. 4/5), :func:`plot_coverage` (Fig. 6),
  :func:`plot_altitude_error` (Fig. 7), :func:`write_figures` and :func:`draw_map` (a map's outline,
  holes and zones over any axes).

Everything is deterministic given the seeds: the episode seed fixes the bandwidth field and the
engine, and the random policy draws from a generator seeded with the same value.
"""

from __future__ import annotations

from .figures import draw_map, figure_runs, plot_altitude_error, plot_coverage, plot_trajectories, write_figures
from .io import check_writable, jsonable, results_document, write_json_atomic, write_text_atomic
from .policies import (POLICIES, SCHEMES, RandomPolicy, make_policy, policy_label, policy_scheme, register_policy,
                       register_policy_scheme)
from .runner import CURVE_DT_S, PAPER_DRONES, run_episode, run_suite
from .tables import COLUMNS, METRIC_COLUMNS, Column, format_table, metric_columns, summarise

__all__ = [
    "PAPER_DRONES",
    "CURVE_DT_S",
    "POLICIES",
    "RandomPolicy",
    "register_policy",
    "SCHEMES",
    "register_policy_scheme",
    "policy_scheme",
    "make_policy",
    "policy_label",
    "run_episode",
    "run_suite",
    "Column",
    "COLUMNS",
    "METRIC_COLUMNS",
    "metric_columns",
    "summarise",
    "format_table",
    "jsonable",
    "results_document",
    "write_json_atomic",
    "write_text_atomic",
    "check_writable",
    "figure_runs",
    "plot_trajectories",
    "plot_coverage",
    "plot_altitude_error",
    "write_figures",
    "draw_map",
]
