"""Pretrained agents shipped with the kit, verified on load.

    from agents import pretrained
    model = pretrained.load("suppress")          # anything with SB3's predict
    kwargs = pretrained.env_kwargs("suppress")   # the exact gym.make kwargs it was trained with
    env = gym.make("DoubleWell-v0", **kwargs)

Each ``{name}.zip`` (SB3) has a card ``{name}.json`` (algo, task, env_kwargs, training
settings, evaluation, and the integrity record below) and a model card ``{name}.md``. Names:
``suppress``, ``jump`` (the single-point agents of the paper case), ``jump_sac``,
``jump_sac_hold``, ``suppress_dr`` (domain-randomized over mu, p, q; it observes them:
evaluate it at a point with ``agents.evaluate.evaluation_kwargs(env_kwargs("suppress_dr"),
mu=..)``) and ``suppress_noninvasive`` (a learned approach to the unstable periodic orbits with
OGY locks on them, [`agents.noninvasive`][agents.noninvasive]: [`load`][agents.pretrained.load] returns the
[`OGYLock`][agents.controllers.OGYLock], which has SB3's ``predict``). [`available`][agents.pretrained.available] lists them.

Verification
------------
One manifest, ``MANIFEST.json`` in the agents' folder, records the sha256 and size of every
shipped file of every agent: the card ``{name}.json``, the model card ``{name}.md`` and the
model ``{name}.zip``. The card records the model's observation and action spaces under
``"spaces"`` and its ``kind`` (``"sb3"``: the SB3 model itself; ``"ogy_lock"``: the model with
the card's OGY locks, [`agents.noninvasive`][agents.noninvasive]). [`card`][agents.pretrained.card] (and so [`env_kwargs`][agents.pretrained.env_kwargs]) and
[`load`][agents.pretrained.load]

1. accept only the name of a shipped agent (a card in the directory; no paths, so
   ``load("../pretrained/suppress")`` is refused);
2. check the files against the manifest before reading them: [`card`][agents.pretrained.card] the card, [`load`][agents.pretrained.load]
   all three. Any edit (one changed number of ``env_kwargs``, a removed ``kind``, an edited lock),
   truncation, corruption or replacement is refused, naming the file; a file that is another
   agent's (two cards swapped, one zip copied over another) is named as that agent's copy;
3. refuse a card without a valid ``kind``;
4. load the model and check its observation and action spaces against the card, and that every
   weight is finite, before returning it.

Each failure raises [`PretrainedError`][agents.pretrained.PretrainedError] (a ValueError) naming the agent and the file.

Shipping a new agent
--------------------
``python scripts/package_pretrained.py RUN_DIR --task suppress --name NAME`` copies the run's
model, evaluates it, writes ``NAME.md`` and then the card through [`write_card`][agents.pretrained.write_card], which
records the spaces (and refuses a model whose spaces differ from those of
``gym.make("DoubleWell-v0", **env_kwargs)``) and the agent's three files in the manifest. By
hand: put ``NAME.zip`` and ``NAME.md`` here and call ``write_card("NAME", {"algo": ..., "kind":
"sb3", "task": ..., "env_kwargs": {...}, ...})``. After an intended edit of a shipped file,
re-record with ``python scripts/package_pretrained.py --recard NAME``.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces

import dwo_env  # noqa: F401 (registers DoubleWell-v0)
from dwo_env.defaults import U_MAX
from dwo_env.params import FIELDS, OscillatorParams

from ..controllers import build_agent
from ..train import algo_class

__all__ = ["load", "env_kwargs", "card", "available", "write_card", "verify_files",
           "space_record", "record_manifest", "PretrainedError", "MANIFEST", "KINDS"]

_DIR = Path(__file__).parent
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_\-]*\Z")
#: The files of an agent ``name`` that its card checksums (besides the card itself).
SHIPPED_SUFFIXES = (".zip", ".md")
#: Every file of an agent that the manifest covers.
MANIFEST_SUFFIXES = (".json", ".md", ".zip")
#: The manifest's file name (in the agents' folder).
MANIFEST = "MANIFEST.json"
#: The kinds of agent a card may declare.
KINDS = ("sb3", "ogy_lock")


class PretrainedError(ValueError):
    """A pretrained agent that is unknown, missing, damaged or inconsistent with its card."""


def _dir(directory) -> Path:
    return _DIR if directory is None else Path(directory)


def available(directory: str | os.PathLike | None = None) -> list[str]:
    """Names of the shipped agents (those with a card ``{name}.json``).

    Parameters
    ----------
    directory : path, optional
        Where the agents live; default this package's folder.
    """
    return sorted(p.stem for p in _dir(directory).glob("*.json")
                  if _NAME.match(p.stem) and p.name != MANIFEST)


def _check_name(name, directory) -> str:
    names = available(directory)
    if not isinstance(name, str) or not _NAME.match(name) or name not in names:
        raise PretrainedError(f"no pretrained agent named {name!r}: allowed {names} (a name, "
                              "not a path)")
    return name


def _manifest(directory) -> dict:
    """The manifest ``{"agents": {name: {file: {"sha256", "bytes"}}}}`` of ``directory``."""
    path = _dir(directory) / MANIFEST
    try:
        man = json.loads(path.read_text())
    except FileNotFoundError:
        raise PretrainedError(f"the pretrained agents' manifest {MANIFEST} is missing from "
                              f"{_dir(directory)}: no file there can be verified") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise PretrainedError(f"the pretrained agents' manifest {MANIFEST} cannot be read "
                              f"({exc})") from exc
    if not isinstance(man, dict) or not isinstance(man.get("agents"), dict):
        raise PretrainedError(f"the pretrained agents' manifest {MANIFEST} is not a manifest (no "
                              "'agents' object)")
    return man


def _verify(name: str, fname: str, directory, man: dict) -> None:
    """Check one file of agent ``name`` against the manifest (size, then sha256)."""
    d = _dir(directory)
    entry = man["agents"].get(name)
    if not isinstance(entry, dict) or not isinstance(entry.get(fname), dict):
        raise PretrainedError(f"pretrained agent {name!r}: {fname} is not in the manifest "
                              f"{MANIFEST} (an agent not shipped with this kit); record it with "
                              f"`python scripts/package_pretrained.py --recard {name}`")
    rec = entry[fname]
    path = d / fname
    if not path.is_file():
        raise PretrainedError(f"pretrained agent {name!r}: its file {fname} is missing from {d}")
    size = path.stat().st_size
    sha = _sha256(path) if size == rec.get("bytes") else None
    if sha == rec.get("sha256"):
        return
    sha = sha or _sha256(path)
    other = [f for a, files in man["agents"].items() if isinstance(files, dict)
             for f, r in files.items() if isinstance(r, dict) and r.get("sha256") == sha and f != fname]
    if other:
        raise PretrainedError(f"pretrained agent {name!r}: {fname} is a copy of {other[0]} (its "
                              f"sha256 is the manifest's record of {other[0]}): the files were "
                              f"swapped or copied over each other; restore {fname} from the "
                              "distribution (e.g. `git checkout agents/pretrained/" + fname + "`), "
                              "do not re-record it")
    if size != rec.get("bytes"):
        raise PretrainedError(f"pretrained agent {name!r}: {fname} has {size} bytes, the manifest "
                              f"records {rec.get('bytes')} (edited, truncated or replaced); restore "
                              "it from the distribution")
    raise PretrainedError(f"pretrained agent {name!r}: {fname} has sha256 {sha[:16]}..., the "
                          f"manifest records {str(rec.get('sha256'))[:16]}... (edited, corrupted or "
                          "replaced); restore it from the distribution")


def card(name: str, directory: str | os.PathLike | None = None) -> dict:
    """The card of agent ``name``: algo, kind, task, env_kwargs, hyperparameters, evaluation.

    The card file is checked against the manifest before it is read.

    Raises
    ------
    PretrainedError
        ``name`` is not a shipped agent; the card differs from the manifest's record (any
        edit), is not valid JSON, or has no valid ``kind``.
    """
    name = _check_name(name, directory)
    path = _dir(directory) / f"{name}.json"
    _verify(name, path.name, directory, _manifest(directory))
    return _read_card(name, path)


def _read_card(name: str, path: Path) -> dict:
    try:
        meta = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise PretrainedError(f"pretrained agent {name!r}: its card {path.name} cannot be read "
                              f"({exc})") from exc
    if not isinstance(meta, dict):
        raise PretrainedError(f"pretrained agent {name!r}: its card {path.name} is not a JSON "
                              "object")
    if meta.get("kind") not in KINDS:
        raise PretrainedError(f"pretrained agent {name!r}: its card {path.name} has kind="
                              f"{meta.get('kind')!r}; allowed {KINDS} (a card must say what "
                              "load returns)")
    return meta


def env_kwargs(name: str, directory: str | os.PathLike | None = None) -> dict:
    """The exact ``gym.make("DoubleWell-v0", **kwargs)`` arguments the agent was trained with."""
    return dict(card(name, directory)["env_kwargs"])


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _file_record(path: Path) -> dict:
    return {"sha256": _sha256(path), "bytes": path.stat().st_size}


def verify_files(name: str, directory: str | os.PathLike | None = None) -> dict:
    """Check every shipped file of agent ``name`` (card, model card, model) against the manifest.

    Returns
    -------
    dict
        The card.

    Raises
    ------
    PretrainedError
        A file is missing, not in the manifest, or its size or sha256 differs from the
        manifest's (edited, truncated, corrupted, replaced, or another agent's file); the card
        has no valid ``kind``.
    """
    name = _check_name(name, directory)
    man = _manifest(directory)
    for s in MANIFEST_SUFFIXES:
        _verify(name, f"{name}{s}", directory, man)
    return _read_card(name, _dir(directory) / f"{name}.json")


def record_manifest(name: str, directory: str | os.PathLike | None = None) -> dict:
    """Record the sha256 and size of agent ``name``'s card, model card and model in the
    manifest (created if missing); returns the agent's entry."""
    d = _dir(directory)
    path = d / MANIFEST
    try:
        man = _manifest(directory)
    except PretrainedError:
        if path.exists():
            raise
        man = {"description": "sha256 and size of every shipped file of every pretrained agent "
                              "(agents.pretrained verifies them on card() and load())",
               "agents": {}}
    entry = {f"{name}{s}": _file_record(d / f"{name}{s}") for s in MANIFEST_SUFFIXES}
    man["agents"][name] = entry
    man["agents"] = dict(sorted(man["agents"].items()))
    path.write_text(json.dumps(man, indent=2) + "\n")
    return entry


def space_record(space) -> dict:
    """A JSON-able record of a gymnasium Box space (type, shape, dtype, low, high)."""
    if not isinstance(space, spaces.Box):
        raise PretrainedError(f"only Box spaces are recorded, got {type(space).__name__}")
    return {"type": "Box", "shape": list(space.shape), "dtype": str(space.dtype),
            "low": [float(v) for v in np.ravel(space.low)],
            "high": [float(v) for v in np.ravel(space.high)]}


def _check_spaces(name: str, meta: dict, model) -> None:
    rec = meta.get("spaces")
    if not isinstance(rec, dict) or set(rec) != {"observation_space", "action_space"}:
        raise PretrainedError(f"pretrained agent {name!r}: its card records no spaces; re-record "
                              f"them with `python scripts/package_pretrained.py --recard {name}`")
    for key in ("observation_space", "action_space"):
        try:
            got = space_record(getattr(model, key))
        except PretrainedError as exc:
            raise PretrainedError(f"pretrained agent {name!r}: {key}: {exc}") from None
        if got != rec[key]:
            diff = [k for k in rec[key] if rec[key].get(k) != got.get(k)]
            raise PretrainedError(f"pretrained agent {name!r}: the model's {key} (shape "
                                  f"{got['shape']}, {got['dtype']}) differs from its card's (shape "
                                  f"{rec[key].get('shape')}, {rec[key].get('dtype')}) in {diff}: "
                                  f"{name}.zip is not this agent's model")


def _check_weights(name: str, model) -> None:
    import torch  # lazy: an optional extra, needed only here

    for pname, p in model.policy.state_dict().items():
        if torch.is_floating_point(p) and not bool(torch.isfinite(p).all()):
            raise PretrainedError(f"pretrained agent {name!r}: weight {pname} holds non-finite "
                                  "values (corrupted model)")


def load(name: str, directory: str | os.PathLike | None = None):
    """The verified SB3 model of agent ``name`` (on the CPU).

    Parameters
    ----------
    name : str
        One of [`available`][agents.pretrained.available] (a name, not a path).
    directory : path, optional
        Where the agents live; default this package's folder.

    Returns
    -------
    stable_baselines3 BaseAlgorithm or agents.controllers.OGYLock
        The model, after its files matched the card's checksums, its spaces the card's spaces,
        and its weights were found finite; for a card of kind ``"ogy_lock"``
        (``suppress_noninvasive``) the model wrapped with the card's OGY locks.

    Raises
    ------
    PretrainedError
        Unknown name; a missing, truncated, corrupted or replaced file; a model SB3 cannot read;
        spaces that differ from the card's; non-finite weights. The message names the agent.
    """
    meta = verify_files(name, directory)
    path = _dir(directory) / f"{name}.zip"
    try:
        cls = algo_class(meta.get("algo"))
    except ValueError as exc:
        raise PretrainedError(f"pretrained agent {name!r}: {exc}") from None
    try:
        model = cls.load(path, device="cpu")
    except Exception as exc:  # noqa: BLE001 (SB3 raises anything from a bad archive)
        raise PretrainedError(f"pretrained agent {name!r}: {path.name} cannot be loaded as a "
                              f"{meta['algo'].upper()} model ({type(exc).__name__}: {exc})") from exc
    _check_spaces(name, meta, model)
    _check_weights(name, model)
    if meta["kind"] == "ogy_lock":
        # a learned approach with OGY locks on the UPOs (agents.noninvasive): the card holds the
        # locks' orbits and gains' settings
        try:
            kw = meta["env_kwargs"]
            params = OscillatorParams(**{k: kw[k] for k in FIELDS if k in kw})
            return build_agent(model, params, float(kw.get("u_max", U_MAX)), meta["locks"])
        except (KeyError, TypeError, ValueError) as exc:
            raise PretrainedError(f"pretrained agent {name!r}: the OGY locks of {name}.json do not "
                                  f"build ({type(exc).__name__}: {exc})") from exc
    return model


def write_card(name: str, meta: dict, model=None, directory: str | os.PathLike | None = None,
               *, check_env: bool = True) -> dict:
    """Write the card ``{name}.json``: ``meta`` plus the checksums of the files and the spaces,
    then record the agent's three files in the manifest ([`record_manifest`][agents.pretrained.record_manifest]).

    ``{name}.zip`` and ``{name}.md`` must already be in ``directory`` (the model card is
    checksummed too: write it first).

    Parameters
    ----------
    name : str
        The agent's name (letters, digits, ``_``, ``-``).
    meta : dict
        The card's content: at least ``algo``, ``kind`` (one of `KINDS`), ``task`` and
        ``env_kwargs``; any ``files`` or ``spaces`` in it are replaced.
    model : SB3 model, optional
        The model in ``{name}.zip`` (loaded from it when None); its spaces are recorded.
    directory : path, optional
        Default this package's folder.
    check_env : bool
        Refuse a model whose spaces differ from ``gym.make("DoubleWell-v0", **env_kwargs)``'s
        (default True).

    Returns
    -------
    dict
        The card as written.
    """
    if not isinstance(name, str) or not _NAME.match(name):
        raise PretrainedError(f"name={name!r}: allowed letters, digits, '_' and '-' (not a path)")
    for key in ("algo", "kind", "task", "env_kwargs"):
        if key not in meta:
            raise PretrainedError(f"meta for pretrained agent {name!r} lacks {key!r}")
    if meta["kind"] not in KINDS:
        raise PretrainedError(f"meta for pretrained agent {name!r}: kind={meta['kind']!r}; allowed "
                              f"{KINDS}")
    d = _dir(directory)
    for s in SHIPPED_SUFFIXES:
        if not (d / f"{name}{s}").is_file():
            raise PretrainedError(f"pretrained agent {name!r}: write {name}{s} into {d} before "
                                  "its card")
    if model is None:
        model = algo_class(meta["algo"]).load(d / f"{name}.zip", device="cpu")
    spaces_ = {"observation_space": space_record(model.observation_space),
               "action_space": space_record(model.action_space)}
    if check_env:
        env = gym.make("DoubleWell-v0", **meta["env_kwargs"])
        try:
            for key in spaces_:
                if space_record(getattr(env, key)) != spaces_[key]:
                    raise PretrainedError(f"pretrained agent {name!r}: the model's {key} differs "
                                          "from gym.make('DoubleWell-v0', **env_kwargs)'s: wrong "
                                          "model or env_kwargs")
        finally:
            env.close()
    _check_weights(name, model)
    out = {k: v for k, v in meta.items() if k not in ("files", "spaces")}
    out["spaces"] = spaces_
    out["files"] = {f"{name}{s}": _file_record(d / f"{name}{s}") for s in SHIPPED_SUFFIXES}
    (d / f"{name}.json").write_text(json.dumps(out, indent=2, default=float) + "\n")
    record_manifest(name, d)
    return out
