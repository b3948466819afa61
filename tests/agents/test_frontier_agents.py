"""The agents trained against the optimal frontier (issue 18): jump_small_force and suppress_fast."""

import numpy as np

from agents import pretrained
from agents.evaluate import evaluate


def test_jump_small_force_meets_the_switch_commands_at_the_small_force():
    card = pretrained.card("jump_small_force")
    assert card["env_kwargs"]["u_max"] == 0.05 and card["env_kwargs"]["mu"] == 0.05
    model = pretrained.load("jump_small_force")
    res = evaluate(model, "jump", env_kwargs=card["evaluation"]["env_kwargs"], n=4, periods=60,
                   transient=10, lyapunov=False, seed=2000)   # starts of its own, not the card's
    m = res.metrics
    assert m["commands"] >= 20
    assert m["met"] >= 0.9
    assert 3.0 <= m["switch_time"] <= 4.5   # the DP's 3.9 (docs/optimal.md), x 1.15
    # the card's own evaluation says the same on its 32 starts x 500 periods
    ev = card["evaluation"]["metrics"]
    assert ev["met"] >= 0.9 and ev["switch_time"] <= 1.15 * card["frontier"]["dp"]["switch_time"]


def test_reproduce_points_at_the_imitation_driver(capsys):
    from agents.cli import main

    assert main(["reproduce", "jump_small_force"]) == 2
    assert "scripts/train_frontier_agents.py --agents jump_small_force" in capsys.readouterr().out


def test_suppress_fast_captures_fast_and_then_lets_go():
    """On starts of its own (not the card's): every start is captured on an orbit, under the strict
    rule, within a few periods, and the force is zero afterwards; the card's own evaluation meets
    the issue's targets against the frontier it records."""
    from agents.evaluate import capture_times
    from agents.rollout import rollout
    from dwo_env.policies import as_policy

    card = pretrained.card("suppress_fast")
    assert card["env_kwargs"]["u_max"] == 0.1 and card["env_kwargs"]["mu"] == 0.24
    agent = pretrained.load("suppress_fast")
    rec = rollout(as_policy(agent), card["env_kwargs"], n_envs=8, periods=60, seed=2000)
    u = rec["u"][1:]
    cps = int(round(rec["period"] / rec["dt"]))
    ct = capture_times(rec["x"], rec["v"], u, cps, tol=1e-5)
    assert np.isfinite(ct).all(), ct
    assert np.median(ct) <= 8, ct          # the card: a median of <= 5 on 32 starts
    assert np.abs(u[-20 * cps:]).max() <= 1e-4
    fr = card["frontier"]
    m = fr["agent"]
    assert m["captured_strict"] >= 0.95 and m["capture_time_strict_median"] <= 5
    assert m["u_abs_steady_max"] <= 1e-4
    # the ratio recomputed from the card's frontier points (staircase rule), not read from the card
    t = m["capture_time_strict_median"]
    stair = min(p["effort_median"] for p in fr["points"]
                if p["captured_strict"] >= 0.5 and p["capture_time_strict_median"] <= t)
    assert m["effort_median"] <= 1.25 * stair
