"""The ``dwo`` command line, in-process (agents.cli.main) with tiny budgets."""

import json

import numpy as np
import pytest
import yaml

from agents.cli import compare_to_card, main
from agents import pretrained

pytest.importorskip("stable_baselines3")

_EVAL = ["--n", "2", "--periods", "60", "--transient", "10"]


def test_help_shows_defaults_and_run_dir(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["evaluate", "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "(default: 1000)" in out and "run:DIR" in out and "runs:GLOB" in out
    with pytest.raises(SystemExit):
        main(["train", "--help"])
    out = capsys.readouterr().out
    assert "--resume" in out and "(default: 500000)" in out


def test_short_horizon_is_a_clear_error_not_a_traceback(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["evaluate", "--periods", "100", "--policy", "zero"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "periods - transient >= 50" in err and "--transient 50" in err
    with pytest.raises(SystemExit) as exc:
        main(["evaluate", "--periods", "100", "--transient", "-1", "--policy", "zero"])
    assert exc.value.code == 2 and "--transient -1" in capsys.readouterr().err
    # the evaluation's one closed-loop run covers whole periods
    with pytest.raises(SystemExit) as exc:
        main(["evaluate", "--periods", "160.5", "--policy", "zero"])
    assert exc.value.code == 2 and "--periods 160.5: allowed a whole number" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["train", "--task", "suppress", "--eval-freq", "1000", "--eval-periods", "200.5"])
    assert exc.value.code == 2 and "--eval-periods 200.5: allowed a whole number" in capsys.readouterr().err


def _usage_error(capsys, argv) -> str:
    """The message of a usage error (exit status 2) of ``dwo argv``."""
    capsys.readouterr()
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2, argv
    return capsys.readouterr().err


def test_unknown_policy_lists_the_valid_names(capsys):
    assert "unknown policy 'foo'; allowed: pretrained, pretrained:NAME, run:DIR" in _usage_error(
        capsys, ["evaluate", "--policy", "foo", *_EVAL])
    err = _usage_error(capsys, ["evaluate", "--policy", "pretrained:nope", *_EVAL])
    assert "no shipped agent 'nope'; available:" in err and "pretrained:suppress" in err
    assert "not a run folder" in _usage_error(capsys, ["evaluate", "--policy", "run:/nonexistent/run", *_EVAL])
    assert "no run folders" in _usage_error(capsys, ["evaluate", "--policy", "runs:/nonexistent/*", *_EVAL])


@pytest.mark.parametrize("argv,needle", [
    (["evaluate", "--n", "0"], "--n: '0': allowed an integer >= 1"),
    (["evaluate", "--env-kwargs", "mu:abc", "--policy", "zero"], "--env-kwargs: mu='abc' must be a real number"),
    (["evaluate", "--env-kwargs", "u_max:0", "--policy", "zero"], "u_max=0 is out of range"),
    (["evaluate", "--env-kwargs", "mu", "--policy", "zero"], "expected key:value"),
    (["evaluate", "--periods", "abc"], "--periods: 'abc': allowed a finite number > 0"),
    (["train", "--timesteps", "abc"], "--timesteps: 'abc' is not a number: allowed a step count >= 1"),
    (["train", "--timesteps", "1.5"], "allowed a step count >= 1"),
    (["train", "--env-kwargs", "foo:1"], "unknown DoubleWell-v0 argument(s) ['foo']"),
    (["aggregate", "/nonexistent/evaluation.npz"], "'/nonexistent/evaluation.npz': no such file"),
    (["aggregate", "x.npz", "--n-boot", "10"], "--n-boot: '10': allowed an integer >= 100"),
    (["reproduce", "suppress", "--steps", "1e"], "--steps: '1e' is not a number"),
])
def test_bad_input_is_a_named_usage_error(capsys, argv, needle):
    err = _usage_error(capsys, argv)
    assert needle in err and "Traceback" not in err


def test_train_offers_only_algorithms_with_hyperparameters(capsys):
    from agents.train import HYPERPARAMS_DIR

    with pytest.raises(SystemExit):
        main(["train", "--help"])
    out = capsys.readouterr().out
    for algo in ("ppo", "sac", "td3"):
        has = (HYPERPARAMS_DIR / f"{algo}.yml").exists()
        assert (algo in out.split("--algo {")[1].split("}")[0]) == has, algo
    if not (HYPERPARAMS_DIR / "td3.yml").exists():
        assert "invalid choice: 'td3'" in _usage_error(capsys, ["train", "--algo", "td3"])


def test_version_and_help_name_every_policy_and_shipped_agent(capsys):
    import dwo_env
    from agents import pretrained

    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0 and capsys.readouterr().out.strip() == f"dwo-env {dwo_env.__version__}"
    for argv in (["--help"], ["evaluate", "--help"]):
        with pytest.raises(SystemExit):
            main(argv)
        out = capsys.readouterr().out
        assert "ogy" in out and "ogy-all" in out, argv
        for name in pretrained.available():
            assert name in out, (argv, name)


def test_missing_extra_gives_an_install_hint(monkeypatch, capsys):
    import sys

    monkeypatch.setitem(sys.modules, "stable_baselines3", None)  # import raises ModuleNotFoundError
    rc = main(["train", "--timesteps", "64", "--no-progress", "--no-final-eval", "--eval-freq", "0",
               "--checkpoint-freq", "0", "--out", "/nonexistent/should-not-be-created"])
    err = capsys.readouterr().err
    assert rc == 1 and "stable_baselines3" in err and "pip install 'dwo-env[agents]'" in err


def test_a_row_does_not_depend_on_the_other_policies_listed(tmp_path, capsys):
    # the shipped agent's reward weights (effort_weight 3) used to be applied to every row when it
    # was listed: one reward for every row now, the task's, stated in the header and the json
    for task, name, other in (("suppress", "pyragas", "pretrained"), ("jump", "pump", "pretrained")):
        docs = []
        for k, policies in enumerate(([name], [other, name])):
            out = tmp_path / f"{task}{k}"
            assert main(["evaluate", "--task", task, "--policy", *policies, *_EVAL, "--no-progress",
                         "--out", str(out)]) == 0
            printed = capsys.readouterr().out
            doc = json.loads((out / "evaluation.json").read_text())
            docs.append(doc)
            header = f"effort_weight={doc['reward']['effort_weight']:g}"
            assert header in printed and "reward (every row)" in printed
            # evaluation.txt holds what the console printed: the header, the table and the legend
            assert printed.startswith((out / "evaluation.txt").read_text().rstrip("\n"))
        assert docs[0]["reward"] == docs[1]["reward"]
        assert docs[0]["reward"]["effort_weight"] == {"suppress": 0.5, "jump": 0.1}[task]
        assert docs[0]["env_kwargs"] == docs[1]["env_kwargs"]
        alone, listed = docs[0]["rows"][0], docs[1]["rows"][1]
        assert alone["policy"] == listed["policy"]
        for key in ("return", "u_rms", "K", "in_target"):
            assert alone[key] == listed[key], (task, key)
    assert docs[1]["env_kwargs"]["mu"] == 0.05  # jump: the task's evaluation point, listed or not


def test_aggregate_refuses_to_pool_different_policies(tmp_path, capsys):
    out = tmp_path / "ev"
    assert main(["evaluate", "--policy", "zero", "pyragas", *_EVAL, "--no-progress", "--out", str(out)]) == 0
    err = _usage_error(capsys, ["aggregate", str(out / "per_start.npz")])
    assert "2 different policies" in err and "--mixed" in err
    assert main(["aggregate", str(out / "per_start.npz"), "--mixed", "--n-boot", "100"]) == 0
    captured = capsys.readouterr()
    assert "WARNING" in captured.err and "2 runs x 2 starts" in captured.out


def test_cli_and_python_evaluate_agree_on_the_seed(tmp_path, capsys):
    from agents import controllers as C
    from agents.evaluate import evaluate
    from agents.stats import load_scores

    assert main(["evaluate", "--policy", "zero", "--env-kwargs", "mu:0.24", "u_max:0.1", *_EVAL,
                 "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "[0, 0]" not in out  # a spreadless column is printed without an interval
    scores, runs, meta = load_scores(tmp_path / "per_start.npz")
    assert runs == ["uncontrolled"] and meta["seed"] == 1000
    py = evaluate(C.ZeroControl(0.1), "suppress", env_kwargs={"mu": 0.24, "u_max": 0.1}, n=2, periods=60,
                  transient=10)  # Python's default seed
    np.testing.assert_array_equal(scores["uncontrolled/u_rms"], py.per_ic["u_rms"])
    np.testing.assert_array_equal(scores["uncontrolled/return"], py.per_ic["return"])


def test_train_seeds_final_evaluation_resume_and_runs_aggregate(tmp_path, capsys):
    import stable_baselines3 as sb3

    from agents.stats import load_scores

    tiny = ["--params", "n_steps:64", "batch_size:128", "n_epochs:1", "n_envs:2", "--env-kwargs",
            "max_periods:5", "effort_weight:7.0", "mu:0.3", "--eval-freq", "0", "--checkpoint-freq", "128", "--no-progress"]
    final = ["--final-n", "2", "--final-periods", "60", "--transient", "10"]
    assert main(["train", "--seeds", "0-1", "--timesteps", "256", *tiny, *final, "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    (group,) = tmp_path.glob("ppo_suppress_seeds_*")
    runs = sorted(p for p in group.glob("s*") if p.is_dir())
    assert [r.name for r in runs] == ["s0", "s1"]
    assert out.count("final evaluation (2 starts, 60 periods, seed 1000)") == 2
    assert "across 2 seeds" in out and "IQM" in out
    assert (group / "aggregate.txt").exists()
    for r in runs:
        assert json.loads((r / "args.json").read_text())["seed"] == int(r.name[1:])
    train_scores, names, _ = load_scores(group / "scores.npz")
    assert names == ["s0", "s1"] and train_scores["u_rms"].shape == (2, 2)
    # dwo evaluate runs:GLOB with the same settings re-obtains the same per-start numbers
    # (one reward for every row of an evaluation: the runs' weight is given, as for any row)
    assert main(["evaluate", "--policy", f"runs:{group}/s*", *_EVAL, "--env-kwargs", "effort_weight:7.0",
                 "--out", str(tmp_path / "ev")]) == 0
    out = capsys.readouterr().out
    assert "2 runs x 2 starts" in out
    ev_scores, names, meta = load_scores(tmp_path / "ev" / "runs0" / "scores.npz")
    assert names == ["s0", "s1"] and meta["pattern"].startswith("runs:")
    for key in ("u_rms", "return", "regular"):
        np.testing.assert_array_equal(ev_scores[key], train_scores[key])
    # dwo aggregate re-aggregates the runs' saved per-start arrays into the same table
    assert main(["aggregate", *(str(r / "evaluation.npz") for r in runs), "--out", str(tmp_path / "j.npz")]) == 0
    out = capsys.readouterr().out
    table = (group / "aggregate.txt").read_text().splitlines()[1:]
    assert out.splitlines()[1:len(table) + 1] == table
    joined, names, _ = load_scores(tmp_path / "j.npz")
    assert names == ["s0", "s1"]
    np.testing.assert_array_equal(joined["u_rms"], train_scores["u_rms"])
    # resume the first seed to 512 steps from its latest checkpoint
    assert main(["train", "--resume", str(runs[0]), "--timesteps", "512", "--eval-freq", "0",
                 "--checkpoint-freq", "128", "--no-progress", "--no-final-eval"]) == 0
    assert sb3.PPO.load(runs[0] / "model.zip", device="cpu").num_timesteps == 512


def test_bad_seeds_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["train", "--seeds", "3-1", "--no-progress"])
    assert exc.value.code == 2 and "--seeds '3-1'" in capsys.readouterr().err


def test_compare_to_card():
    card = {"u_rms": 0.007, "u_rms_lo": 0.0066, "u_rms_hi": 0.0076, "saturation": 0.0, "saturation_lo": 0.0,
            "saturation_hi": 0.0, "u_rms_median": 0.0077, "lambda1": float("nan"), "lambda1_lo": float("nan"),
            "lambda1_hi": float("nan")}
    inside = {"u_rms": 0.0070, "u_rms_lo": 0.0068, "u_rms_hi": 0.0072, "saturation": 0.0,
              "u_rms_median": 0.009, "lambda1": float("nan")}
    rows, ok = compare_to_card(card, inside)
    assert ok and {r[0]: r[3] for r in rows} == {"u_rms": "ok", "saturation": "ok", "u_rms_median": "-",
                                                 "lambda1": "-"}
    rows, ok = compare_to_card(card, dict(inside, u_rms=0.0080))
    assert not ok and dict((r[0], r[3]) for r in rows)["u_rms"] == "OUTSIDE"
    rows, ok = compare_to_card(card, dict(inside, saturation=0.01))
    assert not ok


def test_reproduce_quick_check_prints_the_card_beside_the_new_numbers(tmp_path, capsys):
    rc = main(["reproduce", "suppress", "--steps", "256", *_EVAL, "--no-progress", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert rc == 0  # a quick check (fewer steps than the card's): reported, not enforced
    assert "card [95% CI]" in out and "reproduced [95% CI]" in out and "do not apply" in out
    m = pretrained.card("suppress")["evaluation"]["metrics"]
    # the card's return with its interval (Student t, issue 22), as the card records them
    assert f"{m['return']:.4g} [{m['return_lo']:.3g}, {m['return_hi']:.3g}]" in out
    (run,) = tmp_path.glob("reproduce_suppress_*")
    assert (run / "reproduce.npz").exists()
    with pytest.raises(SystemExit) as exc:
        main(["reproduce", "nope"])
    assert exc.value.code == 2


def test_reproduce_run_with_another_config_is_only_a_quick_check(tmp_path, capsys):
    from agents.train import train

    run = train("ppo", "suppress", seed=5, timesteps=128, out=str(tmp_path), name="r", progress_bar=False,
                hyperparams={"n_steps": 64, "batch_size": 128, "n_epochs": 1, "n_envs": 2})
    assert main(["reproduce", "suppress", "--run", str(run), *_EVAL]) == 0
    out = capsys.readouterr().out
    assert "was not trained with the card's" in out and f"steps 128 vs {int(pretrained.card('suppress')['hyperparams']['n_timesteps']):,}" in out


@pytest.mark.parametrize("init_model, says", [
    # a shipped file that has changed since (the sha256 the card records is not the file's:
    # suppress_dr, before issue 19 re-shipped it, named suppress.zip as it was then)
    ("agents/pretrained/suppress.zip", "has sha256"),
    ("agents/pretrained/no_such_agent.zip", "is missing"),
])
def test_reproduce_refuses_a_warm_start_that_is_not_the_cards(monkeypatch, capsys, init_model, says):
    card = {k: v for k, v in pretrained.card("suppress_dr").items() if k != "warm_start_run"}
    card["hyperparams"] = dict(card["hyperparams"], init_model=init_model)
    card["init_model_sha256"] = "0" * 64
    monkeypatch.setattr(pretrained, "card", lambda name, *a, **k: card)
    with pytest.raises(SystemExit) as exc:
        main(["reproduce", "suppress_dr", "--steps", "256", "--no-progress"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert f"warm-started from {init_model}, which {says}" in err and "0" * 64 in err


def test_the_shipped_suppress_dr_retrains_its_warm_start_run(monkeypatch, tmp_path, capsys):
    # the re-shipped suppress_dr is fine-tuned from a dwo train run (warm_start_run), not from a
    # shipped file: reproduce retrains that run first (here only until the stub stops it)
    card = pretrained.card("suppress_dr")
    assert card["hyperparams"]["init_model"] == "warm_start_run/model.zip"
    ws = card["warm_start_run"]
    assert "randomize" not in ws["env_kwargs"] and "randomize" in card["env_kwargs"]
    seen = _stopped_train(monkeypatch)
    with pytest.raises(RuntimeError, match="stop"):
        main(["reproduce", "suppress_dr", "--steps", "256", "--no-progress", "--out", str(tmp_path)])
    assert seen["config"]["env_kwargs"] == ws["env_kwargs"] and "init_model" not in seen
    assert "retraining the run suppress_dr was warm-started from" in capsys.readouterr().out


def _stopped_train(monkeypatch):
    """Replace agents.train.train by a stub that records its keyword arguments and stops the command."""
    import agents.train

    seen = {}

    def fake_train(*args, **kw):
        seen.update(kw)
        raise RuntimeError("stop")

    monkeypatch.setattr(agents.train, "train", fake_train)
    return seen


def test_reproduce_passes_the_cards_warm_start_to_training(monkeypatch, tmp_path):
    # a card warm-started from a shipped file (hyperparams.init_model, checked by its sha256; here
    # jump_sac_hold as if fine-tuned from the shipped jump_sac.zip): the file reaches train()
    import hashlib
    from pathlib import Path

    root = Path(pretrained.__file__).resolve().parents[2]
    digest = hashlib.sha256((root / "agents/pretrained/jump_sac.zip").read_bytes()).hexdigest()
    card = {k: v for k, v in pretrained.card("jump_sac_hold").items() if k != "warm_start_run"}
    card["hyperparams"] = dict(card["hyperparams"], init_model="agents/pretrained/jump_sac.zip")
    card["init_model_sha256"] = digest
    monkeypatch.setattr(pretrained, "card", lambda name, *a, **k: card)
    seen = _stopped_train(monkeypatch)
    with pytest.raises(RuntimeError, match="stop"):
        main(["reproduce", "jump_sac_hold", "--steps", "256", "--no-progress", "--out", str(tmp_path)])
    assert seen["init_model"].name == "jump_sac.zip" and seen["init_model"].exists()
    assert hashlib.sha256(seen["init_model"].read_bytes()).hexdigest() == digest


def _best_model_card(monkeypatch, eval_freq):
    """The suppress card as if shipped from a run's best_model.zip chosen every ``eval_freq`` steps."""
    card = dict(pretrained.card("suppress"), selection={
        "model": "best_model.zip", "eval_freq": eval_freq, "eval_n": 2, "eval_periods": 60.0,
        "eval_transient": 10, "best": {"timesteps": eval_freq, "metric": "regular"}})
    monkeypatch.setattr(pretrained, "card", lambda name, *a, **k: card)
    return card


def test_reproduce_retrains_a_best_model_card_with_its_evaluations(monkeypatch, tmp_path, capsys):
    """A card shipped from best_model.zip is retrained with the same periodic evaluation (what
    chose the model), and that run's best_model.zip is the one checked."""
    import agents.train

    _best_model_card(monkeypatch, 128)
    seen = {}
    real_train = agents.train.train

    def spy_train(*args, **kw):
        seen.update(kw)
        return real_train(*args, **kw)

    monkeypatch.setattr(agents.train, "train", spy_train)
    assert main(["reproduce", "suppress", "--steps", "256", *_EVAL, "--no-progress", "--out", str(tmp_path)]) == 0
    assert {k: seen[k] for k in ("eval_freq", "eval_n", "eval_periods", "eval_transient")} == {
        "eval_freq": 128, "eval_n": 2, "eval_periods": 60.0, "eval_transient": 10}
    (run,) = tmp_path.glob("reproduce_suppress_*")
    assert (run / "best_model.zip").exists()
    assert "final model.zip is checked" not in capsys.readouterr().out


def test_reproduce_of_a_best_model_card_says_when_no_evaluation_ran(monkeypatch, tmp_path, capsys):
    """A quick check shorter than the card's evaluation interval has no best_model.zip: it says so
    and checks the final model (a quick check, exit status 0)."""
    _best_model_card(monkeypatch, 10**6)
    assert main(["reproduce", "suppress", "--steps", "256", *_EVAL, "--no-progress", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "this run has none, so its final model.zip is checked" in out and "do not apply" in out


def test_reproduce_trains_for_the_cards_budget_not_the_steps_it_ended_at(monkeypatch, tmp_path):
    """SB3 ends a run at the first whole rollout past its budget (suppress: 4,005,888 steps for
    4e6), and a linear learning-rate schedule runs over the budget: the retrain gets the budget."""
    card = pretrained.card("suppress")
    budget = int(float(card["hyperparams"]["n_timesteps"]))
    assert int(card["n_timesteps"]) > budget
    seen = _stopped_train(monkeypatch)
    with pytest.raises(RuntimeError, match="stop"):
        main(["reproduce", "suppress", "--no-progress", "--out", str(tmp_path)])
    assert seen["timesteps"] == budget


_TINY_HP = {"n_steps": 64, "batch_size": 128, "n_epochs": 1, "n_envs": 2}


def test_train_init_model_warm_starts_and_is_checked(monkeypatch, tmp_path, capsys):
    """dwo train --init-model hands the file to train(); a missing file, or --resume beside it,
    is refused naming the option."""
    with pytest.raises(SystemExit) as exc:
        main(["train", "--init-model", str(tmp_path / "nope.zip"), "--no-progress"])
    assert exc.value.code == 2 and "--init-model" in capsys.readouterr().err
    (tmp_path / "m.zip").write_bytes(b"")
    with pytest.raises(SystemExit) as exc:
        main(["train", "--init-model", str(tmp_path / "m.zip"), "--resume", str(tmp_path), "--no-progress"])
    assert exc.value.code == 2 and "--init-model and --resume" in capsys.readouterr().err
    seen = _stopped_train(monkeypatch)
    with pytest.raises(RuntimeError, match="stop"):
        main(["train", "--init-model", str(tmp_path / "m.zip"), "--no-progress", "--out", str(tmp_path)])
    assert seen["init_model"] == str(tmp_path / "m.zip")


def test_train_init_log_std_needs_a_warm_start_and_a_range(monkeypatch, tmp_path, capsys):
    """--params init_log_std is a usage error without --init-model or outside [-20, 2] (before
    any training); with both it reaches train() as a hyperparameter."""
    with pytest.raises(SystemExit) as exc:
        main(["train", "--params", "init_log_std:-2", "--no-progress", "--out", str(tmp_path)])
    assert exc.value.code == 2 and "init_log_std: only with --init-model" in capsys.readouterr().err
    (tmp_path / "m.zip").write_bytes(b"")
    for bad in ("5", "nan", "x"):
        with pytest.raises(SystemExit) as exc:
            main(["train", "--init-model", str(tmp_path / "m.zip"), "--params", f"init_log_std:{bad}",
                  "--no-progress", "--out", str(tmp_path)])
        assert exc.value.code == 2 and "[-20, 2]" in capsys.readouterr().err
    assert not list(tmp_path.glob("ppo_*"))  # nothing was trained
    seen = _stopped_train(monkeypatch)
    with pytest.raises(RuntimeError, match="stop"):
        main(["train", "--init-model", str(tmp_path / "m.zip"), "--params", "init_log_std:-2.5",
              "--no-progress", "--out", str(tmp_path)])
    assert seen["hyperparams"]["init_log_std"] == -2.5


def test_reproduce_of_a_fine_tuned_card_retrains_its_warm_start_first(monkeypatch, tmp_path, capsys):
    """A card with warm_start_run (fine-tuned from another run's best_model.zip) is reproduced by
    retraining that run with its seed, hyperparameters and evaluation, whose rebuilt weights are
    compared with the recorded sha256; its model then starts the card's own training."""
    import agents.train
    from agents.train import algo_class, parameters_sha256

    first = agents.train.train("ppo", "suppress", seed=3, timesteps=256, out=str(tmp_path / "orig"), name="w",
                               eval_freq=128, eval_n=2, eval_periods=60, eval_transient=10, progress_bar=False,
                               hyperparams=_TINY_HP)
    cfg = yaml.safe_load((first / "config.yml").read_text())
    digest = parameters_sha256(algo_class("ppo").load(first / "best_model.zip", device="cpu"))
    ws = {"algo": "ppo", "task": "suppress", "seed": 3, "source_run": "w", "env_kwargs": cfg["env_kwargs"],
          "hyperparams": {k: v for k, v in cfg.items() if k not in ("algo", "task", "env_kwargs")},
          "n_timesteps": 256, "wall_s": 1.0, "model": "best_model.zip", "parameters_sha256": digest,
          "selection": {"model": "best_model.zip", "eval_freq": 128, "eval_n": 2, "eval_periods": 60.0,
                        "eval_transient": 10, "best": {"timesteps": 128, "metric": "regular"}}}
    card = dict(pretrained.card("suppress"), warm_start_run=ws)
    card["hyperparams"] = dict(card["hyperparams"], init_model="warm_start_run/best_model.zip")
    monkeypatch.setattr(pretrained, "card", lambda name, *a, **k: card)
    real_train, calls = agents.train.train, []

    def spy_train(*args, **kw):
        calls.append((args, kw))
        if len(calls) == 2:
            raise RuntimeError("stop")
        return real_train(*args, **kw)

    monkeypatch.setattr(agents.train, "train", spy_train)
    with pytest.raises(RuntimeError, match="stop"):
        main(["reproduce", "suppress", "--no-progress", "--out", str(tmp_path / "rep")])
    (args1, kw1), (_, kw2) = calls
    assert args1 == ("ppo", "suppress", 3) and kw1["timesteps"] == 256 and kw1["eval_freq"] == 128
    (ws_run,) = (tmp_path / "rep").glob("reproduce_suppress_warm_start_*")
    assert kw2["init_model"] == ws_run / "best_model.zip" and "init_model" not in kw2["config"]
    out = capsys.readouterr().out
    assert "retraining the run suppress was warm-started from (w)" in out
    assert f"warm start rebuilt bitwise: its weights' sha256 is the card's ({digest[:16]}...)" in out
    # a recorded digest that is not the rebuilt one is reported, not hidden
    ws["parameters_sha256"] = "0" * 64
    calls.clear()
    with pytest.raises(RuntimeError, match="stop"):
        main(["reproduce", "suppress", "--no-progress", "--out", str(tmp_path / "rep2")])
    assert "NOTE: the rebuilt warm start's weights differ from the card's" in capsys.readouterr().out
