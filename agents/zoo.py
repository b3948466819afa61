"""rl-zoo3's ``train`` with the periodic evaluation env made from the YAML's ``env_kwargs``.

    python -m agents.zoo --algo ppo --env DoubleWellJump-v0 -conf agents/hyperparams/ppo.yml

takes exactly the arguments of ``python -m rl_zoo3.train`` (``--gym-packages dwo_env`` is added
when missing). rl-zoo3 2.9 builds the envs it trains on from the hyperparameter file's
``env_kwargs``, but its periodic evaluation env (``EvalCallback``, ``--eval-freq``) only from
``--eval-env-kwargs`` or ``--env-kwargs`` on the command line: without them a jump agent
trained at mu = 0.05 is evaluated, and its ``best_model.zip`` chosen, at the default mu = 0.24.
Here the evaluation env gets the training env's kwargs (the file's, or ``--env-kwargs``'s),
as rl-zoo3 already does for ``--env-kwargs``; an explicit ``--eval-env-kwargs`` still wins.
Nothing else of rl-zoo3 changes ([`eval_env_from_yaml`][agents.zoo.eval_env_from_yaml] patches one method, once).
"""

from __future__ import annotations

import sys

__all__ = ["eval_env_from_yaml", "main"]


def eval_env_from_yaml() -> None:
    """Make rl-zoo3's ``ExperimentManager`` give its evaluation env the training env's kwargs
    (the hyperparameter file's ``env_kwargs``, or ``--env-kwargs``) unless ``--eval-env-kwargs``
    was given. Idempotent.

    Raises
    ------
    RuntimeError
        The installed rl-zoo3 does not have the attributes this relies on
        (``ExperimentManager._preprocess_hyperparams``, ``_eval_env_kwargs_args``).
    """
    from rl_zoo3.exp_manager import ExperimentManager  # lazy: an optional extra, needed only here

    original = getattr(ExperimentManager, "_preprocess_hyperparams", None)
    if original is None:
        raise RuntimeError("rl_zoo3.exp_manager.ExperimentManager has no _preprocess_hyperparams: "
                           "this rl-zoo3 version is not supported by agents.zoo")
    if getattr(original, "_dwo_eval_env_from_yaml", False):
        return

    def _preprocess_hyperparams(self, hyperparams):
        out = original(self, hyperparams)
        if not hasattr(self, "_eval_env_kwargs_args"):
            raise RuntimeError("rl_zoo3's ExperimentManager has no _eval_env_kwargs_args: this "
                               "rl-zoo3 version is not supported by agents.zoo")
        if self._eval_env_kwargs_args is None:  # no --eval-env-kwargs: the training env's
            self.eval_env_kwargs = dict(self.env_kwargs)
        return out

    _preprocess_hyperparams._dwo_eval_env_from_yaml = True
    _preprocess_hyperparams.__doc__ = original.__doc__
    ExperimentManager._preprocess_hyperparams = _preprocess_hyperparams


def main(argv=None) -> None:
    """Run ``rl_zoo3.train`` with ``argv`` (default ``sys.argv[1:]``) after
    [`eval_env_from_yaml`][agents.zoo.eval_env_from_yaml]."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if "--gym-packages" not in argv:
        argv += ["--gym-packages", "dwo_env"]
    eval_env_from_yaml()
    from rl_zoo3.train import train  # lazy: an optional extra, needed only here

    old = sys.argv
    sys.argv = ["rl_zoo3.train", *argv]
    try:
        train()
    finally:
        sys.argv = old


if __name__ == "__main__":
    main()
