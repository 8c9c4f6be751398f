"""Scripted policies and the evaluation harness.

The expert (:class:`ExpertPolicy`, the A*-DARP + UF-STC planner run as a policy), scripted
peers (:class:`GreedyPolicy`, :class:`RandomPolicy`, :class:`BoustrophedonPolicy`), the
:class:`Policy` protocol that trained models are wrapped into, and :func:`evaluate`, which scores
every policy by full episodes in the environment.
"""

from __future__ import annotations

from baselines.boustrophedon import BoustrophedonPolicy
from baselines.evaluation import evaluate, parse_seeds, run_episode, summarize
from baselines.expert import ExpertPolicy
from baselines.greedy import GreedyPolicy
from baselines.policy import EnvView, Policy, ScriptedPolicy
from baselines.random_policy import RandomPolicy
from baselines.registry import make_policy, policy_names

__all__ = [
    "BoustrophedonPolicy",
    "EnvView",
    "ExpertPolicy",
    "GreedyPolicy",
    "Policy",
    "RandomPolicy",
    "ScriptedPolicy",
    "evaluate",
    "make_policy",
    "parse_seeds",
    "policy_names",
    "run_episode",
    "summarize",
]
