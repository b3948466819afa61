"""Pretrained agents shipped with the kit.

    from agents import pretrained
    model = pretrained.load("suppress")          # anything with SB3's predict
    kwargs = pretrained.env_kwargs("suppress")   # the exact gym.make kwargs it was trained with
    env = gym.make("DoubleWell-v0", **kwargs)

Each ``{name}.zip`` (SB3) has a ``{name}.json`` (algo, task, env_kwargs, training settings,
evaluation) and a model card ``{name}.md``. Names: ``suppress``, ``jump`` (the single-point
agents of the paper case) and ``suppress_dr`` (domain-randomized over mu, p, q; it observes
them: evaluate it at a point with ``agents.evaluate.evaluation_kwargs(env_kwargs("suppress_dr"),
mu=..)``).
"""

from __future__ import annotations

import json
from pathlib import Path

__all__ = ["load", "env_kwargs", "card", "available"]

_DIR = Path(__file__).parent


def available() -> list[str]:
    """Names of the shipped agents."""
    return sorted(p.stem for p in _DIR.glob("*.zip"))


def card(task: str) -> dict:
    """The metadata of the ``task`` agent (algo, env_kwargs, hyperparameters, evaluation)."""
    path = _DIR / f"{task}.json"
    if not path.exists():
        raise ValueError(f"no pretrained agent for task={task!r}; available: {available()}")
    return json.loads(path.read_text())


def env_kwargs(task: str) -> dict:
    """The exact ``gym.make("DoubleWell-v0", **kwargs)`` arguments the agent was trained with."""
    return dict(card(task)["env_kwargs"])


def load(task: str):
    """The SB3 model for ``task`` (CPU)."""
    from ..train import algo_class

    return algo_class(card(task)["algo"]).load(_DIR / f"{task}.zip", device="cpu")
