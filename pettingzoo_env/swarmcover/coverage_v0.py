"""``swarmcover/Coverage-v0``: a camera-drone swarm covers an area while streaming video.

Module layout follows PettingZoo: :func:`parallel_env` (the native form), :func:`raw_env` (AEC
through ``parallel_to_aec``) and :func:`env` (``raw_env`` plus the order-enforcing wrapper). On
import of :mod:`swarmcover` both forms are registered, so
``pettingzoo.make("parallel", "swarmcover/Coverage-v0", n_drones=6)`` works.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle
from pettingzoo import ParallelEnv
from pettingzoo.utils import wrappers
from pettingzoo.utils.conversions import parallel_to_aec_wrapper

from . import _snapshot
from ._checks import ActionRejected, as_int, as_seed, convert_actions, entropy_seed
from ._engine import World, episode_seed
from ._render import Renderer
from .config import fleet_can_change, resolve_config
from .errors import ActionError, StateError, SwarmcoverError

__all__ = ["CoverageEnv", "parallel_env", "raw_env", "env", "observation_table"]

_RENDER_MODES = ("rgb_array", "human")


class CoverageEnv(ParallelEnv, EzPickle):
    """N camera drones cover an area (the paper's rectangle, or a map with holes, no-fly zones and
    buildings); drone 0 is the leader.

    The dynamics, coverage raster, bandwidth field and quality model run in the Rust engine
    (``swarmcover._engine.World``); this class is a thin PettingZoo shell around it. Agents are
    ``drone_0`` (the leader, slower: 0.7 m/s) … ``drone_{N-1}`` (followers, 1 m/s), all with
    identical spaces. Every drone streams video at the bandwidth available where it flies; a
    cell's quality is the best it was ever seen with (SPEC §1: q = 1 − exp(−b/(L²ρ₀)), flying lower
    raises quality but shrinks the footprint L = 2·z·tan(φ/2)).

    **Action** (per agent): ``Box(-1, 1, (3,), float32)``, a normalised velocity.

    =====  ===============================  ========================================
    index  meaning                          scaled to
    =====  ===============================  ========================================
    0      velocity along x (east)          ±u_max,xy of the agent's role (0.7 / 1.0 m/s)
    1      velocity along y (north)         ±u_max,xy of the agent's role
    2      climb rate                       ±u_max,z (0.1 m/s)
    =====  ===============================  ========================================

    Finite values outside [−1, 1] are **clipped**, then converted to float32 (the rule of
    ``swarmcover._checks.convert_actions``, shared with the AEC and vector envs); NaN/±inf, a
    wrong shape, a non-real or bool dtype, a missing or unknown agent raise
    :class:`swarmcover.ActionError` naming the agent, and the step is not taken (the env stays
    usable). Altitude is held within [z_min, z_max] = [6, 15] m; the geofence stops a drone at
    the area's border, at no-fly zones and at buildings taller than its altitude
    (``geofence_hits`` in the infos; penalty ``reward_w_geofence``). With a ``[wind]`` section the
    air's velocity (mean wind plus Ornstein–Uhlenbeck gusts) is added to the commanded velocity,
    and a GPS error moves the positions the observations show (not the true ones). With
    ``bandwidth_field="cellular"`` the bandwidth is a 3GPP uplink b(x, y, z) to the best base
    station: it depends on the drone's altitude too.

    **Observation** (per agent): ``Box(-1, 1, (D,), float32)``, every value in [−1, 1]; 163 values
    with the defaults (K = 4 neighbours, an 11 × 11 patch). The layout is data:
    ``env.unwrapped.observation_layout()`` returns ``[(name, start, stop, description), ...]``.
    With the default config:

{observation_table}

    On maps with more than the plain rectangle (a polygon, holes, zones) two keep-out blocks
    follow: ``keep_out`` (direction and distance to the nearest keep-out boundary at the drone's
    altitude) and ``keep_out_patch`` (a keep-out channel on the patch's cells);
    ``observation_keep_out`` forces them on or off. With ``comm_range_m`` set, a neighbour slot
    whose drone is farther than the range (horizontally) is all zeros in ``neighbours`` and two
    blocks follow the others; with ``[failures]`` the ``fleet`` block follows, with ``[battery]``
    the ``battery`` block. The blocks the
    scenario modules add, in this order after the default ones:

{feature_table}

    Modules that add no block: ``bandwidth.time_varying`` (an AR(1) drift per ``bandwidth.cell_m``
    cell and moving congestion spots: b changes in time, seen in ``bandwidth`` and
    ``reference_altitude``) and ``bandwidth_field="raster"`` (a measured map from an ``.npy`` or
    CSV file, ``bandwidth.raster.path``; nearest or bilinear).

    ``state()`` / ``state_space``: ``Box(-1, 1, (7N + 2 + S²,))`` with per drone x/W, y/H,
    normalised z, velocity / u_max (3), normalised bandwidth; coverage and progress; an S × S
    (16 × 16) coverage map of the whole area.

    **Reward** (``reward_mode="shared"``, the default): one team reward, the same for every agent:

        r = 100·(w_area·ΔA + w_quality·ΔQ)/A − w_altitude·mean_i(((z_i − H(b_i))/(z_max − z_min))²)
            − w_stitch·[footprint overlap graph not connected] − w_separation·#{pairs closer than 2·R_safe}

    ΔA is the newly covered area, ΔQ = Σ Δq_best·h² the quality gained (first visits gain their
    quality, better revisits the difference), A the area. Defaults: w_area = w_quality = 1,
    w_altitude = 0.01, w_stitch = 0.01, w_separation = 0.1 (``reward_*`` keywords).

    ``reward_mode`` (credit assignment; metrics and the score never depend on it): ``"shared"``
    (the default, above), ``"individual"`` (drone i gets its own terms: the area and quality its
    footprint added — a cell two footprints reach first in one step counts for the lower index —,
    its own altitude error, −w_stitch if its footprint is not linked to the leader's, −w_separation
    per drone closer than 2·R_safe to it, −w_geofence if stopped) or ``"mixed"``:
    (1 − ``reward_mix``)·shared + ``reward_mix``·individual (``reward_mix`` ∈ [0, 1], default 0.5).

    **Episode end**: ``terminated`` when the covered fraction reaches ``coverage_target``
    (0.99); ``truncated`` after ``max_cycles`` steps (20 000 = 2000 s). All agents end together;
    ``agents`` is then empty and ``step`` raises :class:`swarmcover.StateError` until ``reset``.

    **Failures** (``config={"failures": {"schedule": [{"agent": 1, "time_s": 300}],
    "hazard_per_hour": 0.5}}``, off by default): a failed drone stops and leaves the mission. Its
    agent gets ``terminations[agent] = True`` in that step and leaves ``agents`` (an action for it
    afterwards raises :class:`swarmcover.ActionError`); ``possible_agents`` is unchanged and the
    episode goes on while any drone flies (``terminated`` for all when none is left). If the
    leader fails, the lowest-index drone still flying becomes the leader (its bound and ``role``
    flag). Infos carry ``active``; ``metrics()`` adds ``drones_failed`` and
    ``drones_active`` (imposed failures are not the score's ``drones_lost``). Failure times are drawn from the episode seed.

    **Batteries** (``config={"battery": {"capacity_wh": 42.1, "spares": 3}}``, off while
    ``capacity_wh`` is 0): every flying drone draws the rotary-wing power of Zeng, Xu & Zhang
    (IEEE TWC 2019, eq. (12); hover 168.5 W with the defaults) plus m·g·max(v_z, 0) from its
    battery. Below ``reserve_fraction`` of the capacity a drone is *returning*: it no longer
    leads (the leader's role passes to the lowest-index drone in the mission not returning),
    and once within ``home_radius_m`` of its launch point (its start position) it lands: a
    return home (``returns_home``). A drone that runs dry farther away is lost
    (``drones_lost``, the score's penalty). Either way its agent is terminated and leaves
    ``agents``, as a failed one. With ``spares = S`` the last S agents start on the ground, not in
    ``agents``; when a drone leaves the mission the next spare launches (full charge) from its
    start position and *joins* ``agents``: it is in that step's dicts (``terminations`` False;
    its first action was zero) and takes actions from the next step. ``metrics()`` adds
    ``energy_used_wh``, ``returns_home``, ``drones_lost``, ``spares_launched`` and
    ``drones_active``; the vector envs keep all N slots with ``infos["active"]``.

    **Infos** (per agent, every step): ``coverage``, ``new_area_m2``, ``quality_gain_m2``,
    ``mean_quality``, ``stitchable``, ``min_distance_m``, ``unsafe_pairs``,
    ``altitude_rms_error_m``, ``geofence_hits`` (team figures) and ``bandwidth_kbps``, ``reference_altitude_m``,
    ``altitude_error_m``, ``quality``, ``own_new_area_m2``, ``own_quality_gain_m2``, ``own_geofence_hit``
    and ``reward`` (the agent's own; ``reward`` under ``reward_mode``). ``env.unwrapped.metrics()`` returns the
    SPEC §4 benchmark metrics of the episode so far.

    **Arguments**: ``n_drones``, ``max_cycles`` (a plain attribute, read at every reset),
    ``render_mode`` (``"rgb_array"`` or ``"human"``), ``scenario`` (a name from
    :func:`swarmcover.scenarios.names`, the base config), ``config`` (path to a TOML/JSON file or
    a dict, over the scenario) and any scenario field by keyword (see :mod:`swarmcover.config`), e.g.
    ``bandwidth_field="smooth"``, ``area_width_m=150``, ``raster_cell_m=0.2``. Invalid values
    raise :class:`swarmcover.ConfigError` naming the field.

    **Seeding**: ``reset(seed=s)`` (an integer in [0, 2^64 − 1]; numpy integers work, bools and
    floats raise :class:`swarmcover.ArgumentError`) fixes the bandwidth field and everything after
    it, bit for bit across processes. The k-th ``reset()`` without a seed after it plays episode
    seed ``swarmcover._engine.episode_seed(s, k)``, the rule of the vector envs' auto-resets too
    (never seeded: ``s`` comes from OS entropy). A failed reset changes nothing.
    """

    metadata = {
        "name": "swarmcover_coverage_v0",
        "render_modes": list(_RENDER_MODES),
        "render_fps": 30,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        n_drones: int | None = None,
        max_cycles: int | None = None,
        render_mode: str | None = None,
        config: Any = None,
        **fields: Any,
    ):
        EzPickle.__init__(self, n_drones=n_drones, max_cycles=max_cycles, render_mode=render_mode, config=config, **fields)
        if render_mode is not None and render_mode not in _RENDER_MODES:
            raise ValueError(f"render_mode must be one of {_RENDER_MODES} or None, got {render_mode!r}")
        self.render_mode = render_mode
        self.engine = World(resolve_config(config, n_drones=n_drones, max_cycles=max_cycles, **fields))
        self.config: dict[str, Any] = json.loads(self.engine.config_json())
        self._shared_reward = self.config["reward"]["mode"] == "shared"
        # Without [failures] or [battery] every drone flies the whole episode: step skips the
        # active mask.
        self._can_fail = fleet_can_change(self.config)
        self.max_cycles = self.config["max_cycles"]
        n = self.engine.n_drones
        self.possible_agents = [f"drone_{i}" for i in range(n)]
        self.agents: list[str] = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        obs_space = spaces.Box(-1.0, 1.0, (self.engine.obs_dim,), np.float32)
        act_space = spaces.Box(-1.0, 1.0, (3,), np.float32)
        self.observation_spaces = {a: obs_space for a in self.possible_agents}
        self.action_spaces = {a: act_space for a in self.possible_agents}
        self.state_space = spaces.Box(-1.0, 1.0, (self.engine.state_dim,), np.float32)
        # The seed stream: the last seeded reset's seed and the episode index since (issue 13).
        self._seed_base: int | None = None
        self._episode_index = 0
        self._renderer = Renderer()
        self._window = None
        self._clock = None

    @property
    def max_cycles(self) -> int:
        """Truncation step, read at every reset: an integer ≥ 1 (else ``ArgumentError``)."""
        return self._max_cycles

    @max_cycles.setter
    def max_cycles(self, value: int) -> None:
        self._max_cycles = as_int(value, "max_cycles", 1, 2**64 - 1)

    # ----- PettingZoo API -----

    def observation_space(self, agent: str) -> spaces.Box:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        return self.action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            base, index = as_seed(seed), 0
        elif self._seed_base is None:
            base, index = entropy_seed(), 0
        else:
            base, index = self._seed_base, self._episode_index + 1
        self.engine.max_cycles = self.max_cycles
        self.engine.reset(episode_seed(base, index))
        self._seed_base, self._episode_index = base, index  # only once the reset succeeded
        self.agents = self._flying()
        self._renderer.reset()
        self._record_trails()
        obs = self.engine.observe()
        observations = {a: obs[self._index[a]] for a in self.agents}
        infos = self._infos()
        if self.render_mode == "human":
            self.render()
        return observations, infos

    def step(self, actions: Mapping[str, Any]):
        if not self.agents:
            raise StateError(
                "step() called before reset() or after the episode ended (all agents are done); call reset() first"
            )
        batch = self._action_batch(actions)
        try:
            reward, terminated, truncated = self.engine.step(batch)  # clips float32 to [-1, 1]
        except ActionError as e:  # pragma: no cover - convert_actions already checked finiteness
            agent = self.possible_agents[e.agent_index]
            raise ActionError(f"action for agent {agent!r} is not usable: {e}", agent=agent) from None
        obs = self.engine.observe()
        index = self._index
        if not self._can_fail or (len(self.agents) == len(self.possible_agents) and self.engine.active.all()):
            agents = self.agents
            terminations = dict.fromkeys(agents, bool(terminated))
            flying = agents
        else:
            # A drone that left the mission in this step (failure, landing, empty battery) is
            # terminated and leaves ``agents``; a spare launched in this step joins them (it is
            # in this step's dicts, its first action was zero); the episode goes on while any
            # drone flies.
            active = self.engine.active
            was = set(self.agents)
            agents = [a for a in self.possible_agents if a in was or active[index[a]]]
            terminations = {a: bool(terminated) or not active[index[a]] for a in agents}
            flying = [a for a in agents if active[index[a]]]
        observations = {a: obs[index[a]] for a in agents}
        if self._shared_reward:
            rewards = dict.fromkeys(agents, float(reward))
        else:
            own = self.engine.agent_rewards
            rewards = {a: own[index[a]] for a in agents}
        infos = self._infos(agents)
        truncations = dict.fromkeys(agents, bool(truncated))
        self._record_trails()
        self.agents = [] if terminated or truncated else flying
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, infos

    def state(self) -> np.ndarray:
        if self.engine.phase == "needs_reset":
            raise StateError("state() called before reset()")
        return self.engine.state()

    def observation_layout(self) -> list[tuple[str, int, int, str]]:
        """The observation's named blocks: ``[(name, start, stop, description), ...]``."""
        return list(self.engine.observation_layout())

    def positions(self) -> np.ndarray:
        """The drones' positions, shape (N, 3): x, y, z in metres (a copy)."""
        return np.array(self.engine.states, dtype=np.float64)

    def map_geometry(self) -> dict[str, Any]:
        """This episode's map: outline, holes and zones (with ``height_m``; ``inf`` for no-fly
        zones of all altitudes), metres."""
        return self.engine.map_geometry()

    def metrics(self) -> dict[str, Any]:
        """The SPEC §4 metrics of the current episode so far (see ``swarmcover.metrics`` docs)."""
        return json.loads(self.engine.metrics_json())

    # ----- snapshots and pickling -----

    def snapshot(self) -> bytes:
        """The env's whole state as a checked, versioned blob: the engine (RNG stream, raster,
        frontier blocks, bandwidth field, map, metrics) and this shell (agents, ``max_cycles``,
        seed stream). :meth:`restore` on an env of the same config continues bit for bit.
        Renderer trails are not kept (a restored env's trails start at the restored step)."""
        shell = _snapshot.encode_shell(
            _snapshot.ENV_FORMAT,
            {"agents": self.agents, "max_cycles": int(self.max_cycles), "seed_base": self._seed_base, "episode_index": self._episode_index},
        )
        return self.engine.snapshot(shell)

    def restore(self, blob: bytes) -> None:
        """Restores a :meth:`snapshot` of an env with the same config. A truncated, corrupted or
        foreign blob (another config, format version or object) raises
        :class:`swarmcover.ArgumentError` naming the problem, and the env is unchanged."""
        _snapshot.restore_atomic(self.engine, blob, self._apply_shell)

    def _apply_shell(self, raw: bytes) -> None:
        d = _snapshot.decode_shell(raw, _snapshot.ENV_FORMAT)
        running = self.engine.phase == "running"
        agents = d.get("agents")
        if agents != (self._flying() if running else []):
            raise _snapshot.bad(f"agents {agents!r} do not fit an episode in phase {self.engine.phase!r}")
        max_cycles = d.get("max_cycles")
        if not isinstance(max_cycles, int) or isinstance(max_cycles, bool) or max_cycles < 1:
            raise _snapshot.bad(f"max_cycles {max_cycles!r} is not a positive integer")
        base, index = d.get("seed_base"), d.get("episode_index")
        if not (base is None or _snapshot.is_u64(base)) or not _snapshot.is_u64(index):
            raise _snapshot.bad(f"seed stream ({base!r}, {index!r}) is not a pair of unsigned 64-bit integers")
        self.agents = list(agents)
        self.max_cycles = max_cycles
        self._seed_base, self._episode_index = base, index
        self._renderer.reset()
        if self.engine.phase != "needs_reset":
            self._record_trails()

    def __getstate__(self) -> dict[str, Any]:
        # EzPickle's constructor arguments, plus the snapshot: the copy continues mid-episode.
        state = EzPickle.__getstate__(self)
        state["_swarmcover_snapshot"] = self.snapshot()
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        state = dict(state)
        blob = state.pop("_swarmcover_snapshot", None)
        EzPickle.__setstate__(self, state)
        if blob is not None:
            self.restore(blob)

    def render(self):
        if self.render_mode is None:
            import gymnasium

            gymnasium.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        if self.engine.phase == "needs_reset":
            raise StateError("render() called before reset()")
        frame = self._renderer.frame(self.engine)
        if self.render_mode == "rgb_array":
            return frame
        self._show(frame)
        return None

    def close(self):
        if self._window is not None:
            import pygame

            pygame.display.quit()
            pygame.quit()
            self._window = None
            self._clock = None

    # ----- helpers -----

    def _show(self, frame: np.ndarray) -> None:
        try:
            import pygame
        except ImportError as e:  # pragma: no cover - depends on the extra
            from gymnasium.error import DependencyNotInstalled

            raise DependencyNotInstalled('render_mode="human" needs pygame: pip install "swarmcover[render]"') from e
        h, w, _ = frame.shape
        if self._window is None:
            pygame.init()
            pygame.display.init()
            pygame.display.set_caption("swarmcover")
            self._window = pygame.display.set_mode((w, h))
            self._clock = pygame.time.Clock()
        surf = pygame.surfarray.make_surface(np.ascontiguousarray(frame.transpose(1, 0, 2)))
        self._window.blit(surf, (0, 0))
        pygame.event.pump()
        pygame.display.flip()
        self._clock.tick(self.metadata["render_fps"])

    def _record_trails(self) -> None:
        """Adds the drones' positions to the trails a frame draws; without a ``render_mode``
        nothing can draw them, so a training loop does not pay for them."""
        if self.render_mode is not None:
            self._renderer.record(self.engine.states)

    def _action_batch(self, actions: Mapping[str, Any]) -> np.ndarray:
        if not isinstance(actions, Mapping):
            raise ActionError(f"actions must be a dict {{agent: action}}, got {type(actions).__name__}")
        agents = self.agents
        if len(actions) != len(agents) or any(a not in actions for a in agents):
            for a in actions:
                if a not in self._index:
                    raise ActionError(f"unknown agent {a!r} in actions (agents are {agents[0]} … {agents[-1]})", agent=str(a))
                if a not in agents:
                    raise ActionError(f"agent {a!r} has left the mission (terminated); it takes no action", agent=str(a))
            missing = [a for a in agents if a not in actions]
            raise ActionError(f"missing action for agent {missing[0]!r}", agent=missing[0])
        if len(agents) == len(self.possible_agents):
            batch = np.array([self._agent_array(a, actions[a]) for a in agents])
        else:  # drones out of the mission hold still (the engine ignores their rows)
            batch = np.zeros((len(self.possible_agents), 3), np.float32)
            for a in agents:
                batch[self._index[a]] = convert_actions(self._checked(a, actions[a]))
        try:
            return convert_actions(batch)
        except ActionRejected as e:
            agent = self.possible_agents[e.index // 3] if len(agents) < len(self.possible_agents) else agents[e.index // 3]
            raise ActionError(f"action for agent {agent!r} is not usable: {e.reason}", agent=agent) from None

    def _checked(self, agent: str, value: Any) -> np.ndarray:
        arr = self._agent_array(agent, value)
        try:
            convert_actions(arr)
        except ActionRejected as e:
            raise ActionError(f"action for agent {agent!r} is not usable: {e.reason}", agent=agent) from None
        return arr

    def _flying(self) -> list[str]:
        """The agents whose drones are in the mission (all of them unless ``[failures]`` took
        some out)."""
        active = self.engine.active
        return [a for a, on in zip(self.possible_agents, active) if on]

    def check_action(self, agent: str, value: Any) -> np.ndarray:
        """One agent's action as the engine will take it (float32 (3,)), or ``ActionError``
        naming the agent: the same rule as :meth:`step` (the AEC env checks each action with it
        before storing it)."""
        try:
            return convert_actions(self._agent_array(agent, value))
        except ActionRejected as e:
            raise ActionError(f"action for agent {agent!r} is not usable: {e.reason}", agent=agent) from None

    def _agent_array(self, agent: str, value: Any) -> np.ndarray:
        """``value`` as an array of shape (3,) and a real, non-bool dtype, else ``ActionError``."""
        try:
            arr = value if type(value) is np.ndarray else np.asarray(value)
        except (TypeError, ValueError) as e:
            raise ActionError(f"action for agent {agent!r} is not an array: {e}", agent=agent) from e
        if arr.dtype.kind not in "fiu":
            raise ActionError(f"action for agent {agent!r} must be real numbers, got dtype {arr.dtype}", agent=agent)
        if arr.shape != (3,):
            raise ActionError(f"action for agent {agent!r} must have shape (3,), got {arr.shape}", agent=agent)
        return arr

    def _infos(self, agents: list[str] | None = None) -> dict[str, dict[str, Any]]:
        infos = self.engine.agent_infos()
        return {a: infos[self._index[a]] for a in (self.agents if agents is None else agents)}


def observation_table(layout: list[tuple[str, int, int, str]], indent: str = "    ") -> str:
    """An RST table of an observation layout (the docstring's table is this one)."""
    import textwrap

    rows = [(f"{a}" if b - a == 1 else f"{a}–{b - 1}", name, desc) for name, a, b, desc in layout if b > a]
    w0, w1, w2 = max(len(r[0]) for r in rows + [("index", "", "")]), max(len(r[1]) for r in rows), 60
    rule = f"{indent}{'=' * w0}  {'=' * w1}  {'=' * w2}"
    out = [rule, f"{indent}{'index':<{w0}}  {'block':<{w1}}  meaning", rule]
    for idx, name, desc in rows:
        lines = textwrap.wrap(desc, w2) or [""]
        out.append(f"{indent}{idx:<{w0}}  {name:<{w1}}  {lines[0]}")
        out.extend(f"{indent}{'':<{w0}}  {'':<{w1}}  {line}" for line in lines[1:])
    out.append(rule)
    return "\n".join(out)


def markdown_table(layout: list[tuple[str, int, int, str]]) -> str:
    """A Markdown table of an observation layout (the README's table is this one)."""
    rows = ["| index | block | meaning |", "|---|---|---|"]
    for name, a, b, desc in layout:
        if b > a:
            rows.append(f"| {a if b - a == 1 else f'{a}–{b - 1}'} | `{name}` | {desc} |")
    return "\n".join(rows)


def feature_table(indent: str = "    ") -> str:
    """An RST table of the observation blocks each scenario module adds (module, block, size,
    meaning), generated from the layouts of configs that switch each one on."""
    import textwrap

    base = {b[0] for b in World(resolve_config()).observation_layout()}
    rows = []
    modules = (("keep_out", {"observation": {"keep_out": True}}), ("comm_range", {"comm_range_m": 30.0}),
               ("failures", {"failures": {"hazard_per_hour": 1.0}}), ("battery", {"battery": {"capacity_wh": 40.0}}))
    for module, cfg in modules:
        for name, a, b, desc in World(resolve_config(cfg)).observation_layout():
            if name not in base:
                rows.append((module, name, str(b - a), desc))
    w0, w1, w2 = (max(len(r[c]) for r in rows + [("module", "block", "size", "")]) for c in range(3))
    w3 = 60
    rule = f"{indent}{'=' * w0}  {'=' * w1}  {'=' * w2}  {'=' * w3}"
    out = [rule, f"{indent}{'module':<{w0}}  {'block':<{w1}}  {'size':<{w2}}  meaning", rule]
    for mod, name, size, desc in rows:
        lines = textwrap.wrap(desc, w3) or [""]
        out.append(f"{indent}{mod:<{w0}}  {name:<{w1}}  {size:<{w2}}  {lines[0]}")
        out.extend(f"{indent}{'':<{w0}}  {'':<{w1}}  {'':<{w2}}  {line}" for line in lines[1:])
    out.append(rule)
    return "\n".join(out)


CoverageEnv.__doc__ = CoverageEnv.__doc__.replace(
    "{observation_table}", observation_table(World(resolve_config()).observation_layout())
).replace("{feature_table}", feature_table())


def parallel_env(**kwargs: Any) -> CoverageEnv:
    """The native ParallelEnv (see :class:`CoverageEnv` for the arguments)."""
    return CoverageEnv(**kwargs)


class _AecEnv(parallel_to_aec_wrapper):
    """``parallel_to_aec`` that checks each action before storing it (issue 13): a rejected
    action raises ``ActionError`` naming the acting agent and is not kept, so the same agent acts
    again and the env stays usable (PettingZoo's wrapper stored it and failed every later step)."""

    def step(self, action: Any) -> None:
        agent = self.agent_selection
        if not (self.terminations.get(agent) or self.truncations.get(agent)):
            self.env.check_action(agent, action)
        try:
            super().step(action)
        except SwarmcoverError:
            self._actions.pop(agent, None)  # never keep an action the env refused
            raise


def raw_env(**kwargs: Any):
    """AEC form: ``parallel_to_aec`` of :func:`parallel_env` (each action checked before it is
    stored), without extra wrappers."""
    return _AecEnv(parallel_env(**kwargs))


def env(**kwargs: Any):
    """AEC form with the order-enforcing wrapper (PettingZoo's usual ``env()``)."""
    return wrappers.OrderEnforcingWrapper(raw_env(**kwargs))
