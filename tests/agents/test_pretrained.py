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
    return tmp_path


def _edit_card(d, name, **changes):
    path = d / f"{name}.json"
    meta = json.loads(path.read_text())
    meta.update(changes)
    path.write_text(json.dumps(meta))
    return meta


def _rerecord_files(d, name):
    """Make the card's checksums match whatever files are there now (a careless re-packaging)."""
    files = {f"{name}{s}": pretrained._file_record(d / f"{name}{s}") for s in (".zip", ".md")}
    _edit_card(d, name, files=files)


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
    with pytest.raises(PretrainedError, match=r"'suppress': suppress\.zip has 74439 bytes.*truncated"):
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
    with pytest.raises(PretrainedError, match=r"'suppress': suppress\.zip has \d+ bytes"):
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


def test_card_without_checksums_is_refused(tmp_path):
    d = _copy(tmp_path, "suppress")
    meta = json.loads((d / "suppress.json").read_text())
    del meta["files"]
    (d / "suppress.json").write_text(json.dumps(meta))
    with pytest.raises(PretrainedError, match="'suppress': its card records no checksums"):
        pretrained.load("suppress", d)
    (d / "suppress.json").write_text("{not json")
    with pytest.raises(PretrainedError, match=r"'suppress': its card suppress\.json cannot be read"):
        pretrained.load("suppress", d)


def test_write_card_records_checksums_and_spaces_for_a_new_agent(tmp_path):
    src = pretrained._DIR
    shutil.copy(src / "suppress.zip", tmp_path / "suppress_new.zip")
    (tmp_path / "suppress_new.md").write_text("# a new agent\n")
    meta = {k: v for k, v in pretrained.card("suppress").items() if k not in ("files", "spaces")}
    with pytest.raises(PretrainedError, match="name='../x'"):
        pretrained.write_card("../x", meta, directory=tmp_path)
    with pytest.raises(PretrainedError, match="lacks 'env_kwargs'"):
        pretrained.write_card("suppress_new", {"algo": "ppo", "task": "suppress"},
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
