"""Pretrained agents are verified on load (agents.pretrained).

Damage is done to copies in tmp dirs (``load(..., directory=tmp)``), never to the shipped files.
"""

import json
import shutil

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import gymnasium as gym  # noqa: E402

import dwo_env  # noqa: E402,F401
from agents import pretrained  # noqa: E402
from agents.pretrained import PretrainedError  # noqa: E402

SHIPPED = ("jump", "jump_sac", "jump_sac_hold", "suppress", "suppress_dr")


def _copy(tmp_path, *names):
    for n in names:
        for s in (".zip", ".md", ".json"):
            shutil.copy(pretrained._DIR / f"{n}{s}", tmp_path / f"{n}{s}")
    shutil.copy(pretrained._DIR / pretrained.MANIFEST, tmp_path / pretrained.MANIFEST)
    return tmp_path


def _edit_card(d, name, **changes):
    path = d / f"{name}.json"
    meta = json.loads(path.read_text())
    meta.update(changes)
    path.write_text(json.dumps(meta))
    return meta


def _rerecord_files(d, name):
    """Make the card's checksums and the manifest match whatever files are there now (a careless
    re-packaging)."""
    files = {f"{name}{s}": pretrained._file_record(d / f"{name}{s}") for s in (".zip", ".md")}
    _edit_card(d, name, files=files)
    pretrained.record_manifest(name, d)


def test_shipped_agents_are_listed_and_carry_checksums_and_spaces():
    assert set(SHIPPED) <= set(pretrained.available())
    for name in pretrained.available():
        meta = pretrained.verify_files(name)
        assert set(meta["files"]) == {f"{name}.zip", f"{name}.md"}
        assert all(len(r["sha256"]) == 64 for r in meta["files"].values())
        env = gym.make("DoubleWell-v0", **meta["env_kwargs"])
        for key in ("observation_space", "action_space"):   # shape and dtype as the env's
            rec, space = meta["spaces"][key], getattr(env, key)
            assert tuple(rec["shape"]) == space.shape and rec["dtype"] == str(space.dtype)
        env.close()


@pytest.mark.parametrize("name", ["suppress", "jump_sac"])
def test_load_returns_a_model_with_the_cards_spaces(name):
    model = pretrained.load(name)
    meta = pretrained.card(name)
    assert pretrained.space_record(model.observation_space) == meta["spaces"]["observation_space"]
    assert pretrained.space_record(model.action_space) == meta["spaces"]["action_space"]
    env = gym.make("DoubleWell-v0", **pretrained.env_kwargs(name))
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(action)


@pytest.mark.parametrize("bad", ["../pretrained/suppress", "suppress.zip", "/etc/passwd", "",
                                 "nosuch", "SUPPRESS", 3, None])
def test_only_shipped_names_are_accepted(bad):
    for fn in (pretrained.load, pretrained.card, pretrained.env_kwargs):
        with pytest.raises(PretrainedError, match=r"no pretrained agent named .*allowed \[.*suppress"):
            fn(bad)


def test_missing_zip_is_named(tmp_path):
    d = _copy(tmp_path, "suppress")
    (d / "suppress.zip").unlink()
    with pytest.raises(PretrainedError, match=r"'suppress': its file suppress\.zip is missing") as e:
        pretrained.load("suppress", d)
    assert "zip.zip" not in str(e.value)


def test_truncated_zip_is_refused(tmp_path):
    d = _copy(tmp_path, "suppress")
    data = (d / "suppress.zip").read_bytes()
    (d / "suppress.zip").write_bytes(data[: len(data) // 2])
    with pytest.raises(PretrainedError, match=rf"'suppress': suppress\.zip has {len(data) // 2} bytes.*truncated"):
        pretrained.load("suppress", d)
    # with checksums that match the truncated file SB3's own error is wrapped, naming the agent
    _rerecord_files(d, "suppress")
    with pytest.raises(PretrainedError, match=r"'suppress': suppress\.zip cannot be loaded as a PPO"):
        pretrained.load("suppress", d)


def test_flipped_bit_in_the_weights_is_refused(tmp_path):
    d = _copy(tmp_path, "suppress")
    data = bytearray((d / "suppress.zip").read_bytes())
    data[len(data) // 2] ^= 0x10
    (d / "suppress.zip").write_bytes(bytes(data))
    with pytest.raises(PretrainedError, match=r"'suppress': suppress\.zip has sha256 .*corrupted"):
        pretrained.load("suppress", d)


def test_edited_model_card_is_refused(tmp_path):
    d = _copy(tmp_path, "jump")
    with open(d / "jump.md", "a") as f:
        f.write("edited\n")
    with pytest.raises(PretrainedError, match=r"'jump': jump\.md has \d+ bytes"):
        pretrained.load("jump", d)


def test_zip_copied_over_another_agents_is_refused(tmp_path):
    d = _copy(tmp_path, "suppress", "jump")
    shutil.copy(d / "jump.zip", d / "suppress.zip")
    with pytest.raises(PretrainedError, match=r"'suppress': suppress\.zip is a copy of jump\.zip .*"
                                              r"restore suppress\.zip .*do not re-record"):
        pretrained.load("suppress", d)
    # a card whose checksums were re-recorded over the wrong zip: the spaces give it away
    _rerecord_files(d, "suppress")
    with pytest.raises(PretrainedError, match=r"'suppress': the model's observation_space \(shape "
                                              r"\[5\].*card's \(shape \[6\].*not this agent's"):
        pretrained.load("suppress", d)
    # and write_card refuses to record it: its spaces are not those of the card's env
    with pytest.raises(PretrainedError, match="observation_space differs from gym.make"):
        pretrained.write_card("suppress", pretrained.card("suppress", d), directory=d)


def test_non_finite_weights_are_refused(tmp_path):
    import torch

    d = _copy(tmp_path, "suppress")
    model = pretrained.load("suppress")
    with torch.no_grad():
        next(model.policy.parameters()).view(-1)[0] = float("nan")
    model.save(d / "suppress.zip")
    with pytest.raises(PretrainedError, match="weight .* non-finite"):
        pretrained.write_card("suppress", pretrained.card("suppress", d), directory=d)
    _rerecord_files(d, "suppress")
    with pytest.raises(PretrainedError, match=r"'suppress': weight .* non-finite"):
        pretrained.load("suppress", d)


def test_card_not_in_the_manifest_is_refused(tmp_path):
    d = _copy(tmp_path, "suppress")
    (d / pretrained.MANIFEST).unlink()
    with pytest.raises(PretrainedError, match=r"manifest MANIFEST\.json is missing"):
        pretrained.load("suppress", d)
    shutil.copy(d / "suppress.json", d / "mine.json")
    shutil.copy(pretrained._DIR / pretrained.MANIFEST, d / pretrained.MANIFEST)
    with pytest.raises(PretrainedError, match=r"'mine': mine\.json is not in the manifest"):
        pretrained.card("mine", d)
    (d / "suppress.json").write_text("{not json")
    with pytest.raises(PretrainedError, match=r"'suppress': suppress\.json has \d+ bytes"):
        pretrained.load("suppress", d)
    pretrained.record_manifest("suppress", d)   # recorded, still not a card
    with pytest.raises(PretrainedError, match=r"'suppress': its card suppress\.json cannot be read"):
        pretrained.load("suppress", d)


def test_write_card_records_checksums_and_spaces_for_a_new_agent(tmp_path):
    src = pretrained._DIR
    shutil.copy(src / "suppress.zip", tmp_path / "suppress_new.zip")
    (tmp_path / "suppress_new.md").write_text("# a new agent\n")
    meta = {k: v for k, v in pretrained.card("suppress").items() if k not in ("files", "spaces")}
    with pytest.raises(PretrainedError, match="lacks 'kind'"):
        pretrained.write_card("suppress_new", {k: v for k, v in meta.items() if k != "kind"},
                              directory=tmp_path)
    with pytest.raises(PretrainedError, match="name='../x'"):
        pretrained.write_card("../x", meta, directory=tmp_path)
    with pytest.raises(PretrainedError, match="lacks 'env_kwargs'"):
        pretrained.write_card("suppress_new", {"algo": "ppo", "kind": "sb3", "task": "suppress"},
                              directory=tmp_path)
    out = pretrained.write_card("suppress_new", meta, directory=tmp_path)
    assert pretrained.available(tmp_path) == ["suppress_new"]
    assert out["files"]["suppress_new.zip"] == pretrained.card("suppress")["files"]["suppress.zip"]
    assert out["spaces"] == pretrained.card("suppress")["spaces"]
    model = pretrained.load("suppress_new", tmp_path)
    ref = pretrained.load("suppress")
    obs = np.zeros((1, 6), dtype=np.float32)
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0],
                                  ref.predict(obs, deterministic=True)[0])


# --- issue 21: one manifest covers the card, the model card and the model ---------------------
@pytest.mark.parametrize("edit,fname", [
    (lambda m: m["env_kwargs"].update(u_max=0.9), "suppress_noninvasive.json"),   # u_max 0.1 -> 0.9
    (lambda m: m.pop("kind"), "suppress_noninvasive.json"),                       # the bare PPO model
    (lambda m: m["locks"][0].update(radius=m["locks"][0].get("radius", 0.01) * 2), "suppress_noninvasive.json"),
    (lambda m: m["evaluation"]["metrics"].update(regular_lo=0.0), "suppress_noninvasive.json"),
])
def test_any_edit_of_a_card_is_refused_naming_the_file(tmp_path, edit, fname):
    d = _copy(tmp_path, "suppress_noninvasive")
    meta = json.loads((d / fname).read_text())
    edit(meta)
    (d / fname).write_text(json.dumps(meta, indent=2) + "\n")
    for fn in (pretrained.load, pretrained.card, pretrained.env_kwargs, pretrained.verify_files):
        with pytest.raises(PretrainedError, match=rf"'suppress_noninvasive': {fname} has .*manifest"):
            fn("suppress_noninvasive", d)


def test_a_card_without_kind_is_refused_even_when_recorded(tmp_path):
    d = _copy(tmp_path, "suppress")
    _edit_card(d, "suppress", kind=None)
    pretrained.record_manifest("suppress", d)
    with pytest.raises(PretrainedError, match=r"'suppress': its card suppress\.json has kind=None; "
                                              r"allowed \('sb3', 'ogy_lock'\)"):
        pretrained.load("suppress", d)


def test_swapped_cards_get_a_swap_message(tmp_path):
    d = _copy(tmp_path, "suppress", "jump")
    a, b = (d / "suppress.json").read_bytes(), (d / "jump.json").read_bytes()
    (d / "suppress.json").write_bytes(b)
    (d / "jump.json").write_bytes(a)
    with pytest.raises(PretrainedError, match=r"'suppress': suppress\.json is a copy of jump\.json .*"
                                              r"swapped or copied.*do not re-record") as e:
        pretrained.load("suppress", d)
    assert "--recard" not in str(e.value)


def test_an_edited_lock_that_does_not_build_is_a_pretrained_error(tmp_path):
    d = _copy(tmp_path, "suppress_noninvasive")
    meta = _edit_card(d, "suppress_noninvasive")
    meta["locks"] = [{"bogus": 1}]
    (d / "suppress_noninvasive.json").write_text(json.dumps(meta))
    pretrained.record_manifest("suppress_noninvasive", d)   # even if someone re-records it
    with pytest.raises(PretrainedError, match=r"the OGY locks of suppress_noninvasive\.json do not build"):
        pretrained.load("suppress_noninvasive", d)


def test_manifest_covers_every_shipped_file():
    man = json.loads((pretrained._DIR / pretrained.MANIFEST).read_text())
    assert set(man["agents"]) == set(pretrained.available())
    for name, files in man["agents"].items():
        assert set(files) == {f"{name}.json", f"{name}.md", f"{name}.zip"}
        for fname, rec in files.items():
            assert rec == pretrained._file_record(pretrained._DIR / fname)
        assert pretrained.card(name)["kind"] in pretrained.KINDS


def test_card_intervals_are_the_evaluations_own_from_the_shipped_per_start_data():
    # issue 22: the cards' intervals were mean +- 1.96 standard errors; they are now those of
    # agents.evaluate (Student t for the means, Wilson for the proportions), recomputed from the
    # per-start values the card ships
    from agents.evaluate import wilson_interval
    from agents.stats import t_interval

    def num(v):
        return np.nan if v is None else v

    for name in pretrained.available():
        ev = pretrained.card(name)["evaluation"]
        m, per = ev["metrics"], ev["per_start"]
        assert "Student t" in ev["intervals"]
        checked = 0
        for key in ("return", "u_rms", "u_peak", "saturation", "in_target", "K", "lambda1",
                    "effort", "u_rms_steady"):
            if key not in per or key + "_lo" not in m:
                continue
            x = np.array([num(v) for v in per[key]], dtype=float)
            assert len(x) == ev["n"]
            got = np.array([num(m[key]), num(m[key + "_lo"]), num(m[key + "_hi"])], dtype=float)
            np.testing.assert_array_equal(got, np.array(t_interval(x), dtype=float), err_msg=f"{name} {key}")
            checked += 1
        assert checked >= 6
        if "regular" in m:
            lam, K = (np.array([num(v) for v in per[k]], dtype=float) for k in ("lambda1", "K"))
            k = int(np.sum((lam < 0) & (K < 0.1)))
            assert (m["regular_lo"], m["regular_hi"]) == wilson_interval(k, ev["n"])
            assert m["regular"] == k / ev["n"]
