"""The study scripts' command lines: every option documented with its default, and no default
output folder that overwrites the committed figures."""

import argparse
import runpy
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = sorted((ROOT / "scripts").glob("*.py"))


def _parser(monkeypatch, script) -> argparse.ArgumentParser:
    got = {}

    def capture(self, args=None, namespace=None):
        got["parser"] = self
        raise SystemExit(0)

    monkeypatch.setattr(argparse.ArgumentParser, "parse_args", capture)
    ns = runpy.run_path(str(script), run_name="dwo_script_under_test")
    with pytest.raises(SystemExit):
        ns["main"]([])
    return got["parser"]


@pytest.mark.parametrize("script", SCRIPTS, ids=[s.name for s in SCRIPTS])
def test_every_option_has_help_and_shows_its_default(monkeypatch, script):
    ap = _parser(monkeypatch, script)
    assert issubclass(ap.formatter_class, argparse.ArgumentDefaultsHelpFormatter), script.name
    for action in ap._actions:
        assert action.help, (script.name, action.dest)
        if action.option_strings and action.dest in ("out", "dir"):
            default = str(action.default or "")
            assert not default.startswith("figures"), (script.name, default)  # committed figures


def test_package_pretrained_records_how_best_model_was_chosen(tmp_path):
    """package_pretrained --model best_model.zip: the card's selection is the run's periodic
    evaluation (args.json) and its winner (best.json); a run without one is refused, naming --model."""
    import json

    from agents.train import train

    sel = runpy.run_path(str(ROOT / "scripts" / "package_pretrained.py"), run_name="x")["_selection"]
    tiny = {"n_steps": 64, "batch_size": 128, "n_epochs": 1, "n_envs": 2}
    run = train("ppo", "suppress", seed=0, timesteps=256, out=str(tmp_path), name="e", eval_freq=128,
                eval_n=2, eval_periods=60, eval_transient=10, progress_bar=False, hyperparams=tiny)
    info = json.loads((run / "args.json").read_text())
    got = sel(run, "best_model.zip", info)
    assert got == {"model": "best_model.zip", "eval_freq": 128, "eval_n": 2, "eval_periods": 60.0,
                   "eval_transient": 10, "best": json.loads((run / "best.json").read_text())}
    assert sel(run, "model.zip", info) is None
    plain = train("ppo", "suppress", seed=0, timesteps=128, out=str(tmp_path), name="p", progress_bar=False,
                  hyperparams=tiny)
    with pytest.raises(SystemExit, match="--model best_model.zip needs a run trained with --eval-freq"):
        sel(plain, "best_model.zip", json.loads((plain / "args.json").read_text()))


def test_package_pretrained_records_the_run_a_fine_tune_started_from(tmp_path):
    """A run trained with init_model = another run's best_model.zip: the card's warm_start_run is
    that run's recipe (seed, hyperparameters, steps, evaluation) and its weights' sha256; a start
    that is no run's file (a shipped agent's zip) or no start records nothing."""
    import json

    from agents.train import algo_class, parameters_sha256, train

    rec = runpy.run_path(str(ROOT / "scripts" / "package_pretrained.py"), run_name="x")["_warm_start_run"]
    tiny = {"n_steps": 64, "batch_size": 128, "n_epochs": 1, "n_envs": 2}
    first = train("ppo", "suppress", seed=4, timesteps=256, out=str(tmp_path), name="a", eval_freq=128,
                  eval_n=2, eval_periods=60, eval_transient=10, progress_bar=False, hyperparams=tiny)
    got = rec(str(first / "best_model.zip"))
    model = algo_class("ppo").load(first / "best_model.zip", device="cpu")
    assert got["seed"] == 4 and got["source_run"] == "a" and got["model"] == "best_model.zip"
    assert got["hyperparams"]["n_epochs"] == 1 and got["hyperparams"]["n_timesteps"] == 256
    assert got["selection"]["best"] == json.loads((first / "best.json").read_text())
    assert got["parameters_sha256"] == parameters_sha256(model)
    assert rec(None) is None and rec(str(ROOT / "agents" / "pretrained" / "suppress.zip")) is None
    second = train("ppo", "suppress", seed=4, timesteps=128, out=str(tmp_path), name="b", progress_bar=False,
                   hyperparams=tiny, init_model=first / "best_model.zip")
    with pytest.raises(SystemExit, match="only one stage is recorded"):
        rec(str(second / "model.zip"))


def test_dr_box_checks_its_arguments_and_writes_the_points_asked_for(tmp_path, capsys):
    ns = runpy.run_path(str(ROOT / "scripts" / "dr_box.py"), run_name="dwo_script_under_test")
    with pytest.raises(SystemExit):
        ns["main"](["--n", "0"])
    assert "--n must be >= 1, got 0" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        ns["main"](["--periods", "149"])
    assert "--periods must be >= 150" in capsys.readouterr().err
    with pytest.raises(SystemExit, match="neither pretrained:NAME, run:DIR nor a model file"):
        ns["main"](["--models", str(tmp_path / "missing.zip"), "--out", str(tmp_path)])
    with pytest.raises(SystemExit, match="--models: 'pretrained:no_such': no shipped agent 'no_such'"):
        ns["main"](["--models", "pretrained:no_such", "--out", str(tmp_path)])
    with pytest.raises(SystemExit):
        ns["main"](["--pq", "0.5"])
    assert "--pq: pairs p:q of numbers" in capsys.readouterr().err
    # one point (the default grid is 25, ~5 min): mu = 0.24 at the box's centre, where the
    # shipped agent regularizes every start of its card
    ns["main"](["--n", "2", "--periods", "150", "--mus", "0.24", "--pq", "0.5:2.5", "--out", str(tmp_path)])
    import json

    res = json.loads((tmp_path / "dr_box.json").read_text())["results"]["pretrained:suppress_dr"]
    assert set(res) == {"0.24 0.5 2.5"}
    assert res["0.24 0.5 2.5"]["regular"] == 1.0 and 0 < res["0.24 0.5 2.5"]["u_rms"] < 0.01
    assert "| 0.24 | 0.5 | 2.5 | 1.00 /" in (tmp_path / "dr_box.md").read_text()
