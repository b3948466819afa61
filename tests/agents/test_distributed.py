"""agents.distributed: training and evaluating agents on a Dask cluster (moved from
tests/analysis/test_sweep.py: tests mirror the packages)."""

import numpy as np
import pytest

pytest.importorskip("distributed")
pytest.importorskip("stable_baselines3")


def test_train_many_and_evaluate_many_on_a_cluster(client, tmp_path):
    import torch

    from agents.distributed import evaluate_many, load_run, train_many

    cfg = dict(algo="ppo", task="suppress", timesteps=256, out=str(tmp_path),
               hyperparams={"n_steps": 64, "batch_size": 64, "n_epochs": 1, "n_envs": 2},
               env_kwargs={"max_periods": 2})
    runs = train_many([dict(cfg, seed=s, name=f"s{s}") for s in (0, 1)], client)
    assert [r.name for r in runs] == ["s0", "s1"]
    for r in runs:
        assert (r / "model.zip").exists() and (r / "progress.csv").exists()
    here = train_many([dict(cfg, seed=0, name="local", out=str(tmp_path / "here"))])
    a, b = load_run(runs[0])[0].policy, load_run(here[0])[0].policy
    for pa, pb in zip(a.parameters(), b.parameters()):   # same seed, same weights
        assert torch.equal(pa, pb)
    ev = dict(task="suppress", n=2, periods=60, transient=5, lyapunov=False)
    res = evaluate_many([dict(ev, policy=runs[0]), dict(ev, policy="zero")], client)
    assert [r.name for r in res] == ["s0", "uncontrolled"]
    assert np.isfinite(res[0].metrics["return"]) and res[1].metrics["u_rms"] == 0
