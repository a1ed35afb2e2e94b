"""Command-line pieces shared by ``baselines/train_ppo.py`` (SB3) and ``baselines/train_rllib.py``
(RLlib): the PPO hyper-parameters both take, and ``--env KEY=VALUE`` scenario keywords."""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from typing import Any


def add_ppo_arguments(ap: argparse.ArgumentParser) -> None:
    """``--lr --gamma --gae-lambda --ent-coef --net --env`` with the defaults of both scripts."""
    ap.add_argument("--lr", type=float, default=3e-4)
    ap.add_argument("--gamma", type=float, default=0.99)
    ap.add_argument("--gae-lambda", type=float, default=0.95)
    ap.add_argument("--ent-coef", type=float, default=0.01)
    ap.add_argument("--net", type=int, nargs="+", default=[64, 64], help="hidden layer sizes (policy and value)")
    ap.add_argument("--env", nargs="*", default=[], metavar="KEY=VALUE",
                    help="scenario keywords as for CoverageEnv, e.g. reward_scale=1000 (values parsed as JSON, else strings)")


def env_pairs(pairs: Sequence[str]) -> dict[str, Any]:
    """``["reward_scale=1000", "bandwidth_field=smooth"]`` → keywords; values are JSON, else strings."""
    out: dict[str, Any] = {}
    for kv in pairs:
        k, _, v = kv.partition("=")
        try:
            out[k] = json.loads(v)
        except ValueError:
            out[k] = v
    return out
