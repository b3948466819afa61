"""Imitation of a controller by an SB3 policy: DAgger (dataset aggregation) on the env's observations.

    from agents.imitation import dagger, make_student, point_reflection
    model = make_student("ppo", {"task": "jump", "mu": 0.05, "u_max": 0.05})
    res = dagger(MinimumTime(P, 0.05, task="jump"), model, {"task": "jump", "mu": 0.05, "u_max": 0.05},
                 iterations=4, mirror=point_reflection)
    res.model.save("model.zip")          # a plain SB3 zip: PPO.load / SAC.load

Any [`agents.controllers.Controller`][agents.controllers.Controller] (or any policy ``a = teacher(obs[n, d])`` of
normalized actions) can teach. DAgger (Ross, Gordon & Bagnell, AISTATS 2011):

1. roll out the mixture policy -- per env and step the teacher's action with probability
   ``beta_i = beta_decay**i`` (iteration ``i = 0, 1, ...``; ``beta_0 = 1``: the teacher alone),
   the student's deterministic action otherwise -- in the native vector env;
2. label every visited observation with the teacher's action (and, with ``mirror``, the
   mirrored observation with the teacher's action there: the oscillator is symmetric under
   ``(x, v, t) -> (-x, -v, t + T/2)``, which negates every observation column of both tasks, see
   `point_reflection`);
3. aggregate, and fit the student's deterministic action to the labels by supervised regression
   on the whole aggregate (warm-started from the previous iteration's weights);
4. repeat. ``agreement`` (the share of the new on-policy states where student and teacher differ
   by at most ``agree_tol``) is measured on each iteration's fresh states *before* fitting them:
   it is the student's agreement on its own state distribution.

The fitted output is the actor's deterministic action: the Gaussian mean for PPO/A2C (the env
clips it to [-1, 1], so a label at a bound only asks the mean to reach the bound: the loss is
one-sided there, ``relu(1 - m)^2`` for a label +1), ``tanh`` of the mean for SAC (squared error).
PPO's ``log_std`` is not trained here (set it with ``log_std_init`` before an RL fine-tuning).

Where the deployed agent does not use the learner (``learner_states(obs)`` false, e.g. inside
the OGY locks' neighbourhoods of [`agents.controllers.OGYLock`][agents.controllers.OGYLock]), the rollout takes the
teacher's action (the deployed agent's there, when the teacher is the same composition) and
those states are left out of the data.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from analysis.optimal_control import slice_of
from dwo_env.policies import as_policy
from dwo_env.vector_env import make_sb3_vec_env, DoubleWellVectorEnv

from .train import algo_class

__all__ = ["dagger", "DAggerResult", "make_student", "fit_actor", "actor_output", "point_reflection",
           "agreement", "collect", "dp_costs"]


def point_reflection(obs: np.ndarray) -> np.ndarray:
    """The oscillator's symmetry ``(x, v, t) -> (-x, -v, t + T/2)`` on observations: every column
    of both tasks' layouts changes sign (suppress ``[x, v, cos, sin, x(t-T), v(t-T)]``, jump
    ``[x, v, cos, sin, target]``); a policy that respects it is odd, ``pi(-o) = -pi(o)``. Not valid
    with ``observe_params`` (the parameter columns do not change sign)."""
    return -np.asarray(obs)


def make_student(algo: str, env_kwargs: dict, *, net_arch=(64, 64), seed: int = 0,
                 log_std_init: float = -2.0, activation: str = "tanh", phase_grid=None, **model_kwargs):
    """An untrained SB3 model (``"ppo"`` or ``"sac"``, ``MlpPolicy``, CPU) on
    ``DoubleWell-v0(**env_kwargs)``'s spaces, its actor ``net_arch`` wide (the critic too).

    ``phase_grid=(nodes, features)`` puts a [`agents.features.PhaseGridFeatures`][agents.features.PhaseGridFeatures]
    extractor (learned feature grids over ``(x, v)``, one per control phase) in front of the
    MLP; default ``None``: the MLP reads the raw observation.

    The model is bound to a one-env SB3 vector env of the task (so ``model.learn`` can fine-tune
    it; `dwo_env.vector_env.make_sb3_vec_env`); ``model_kwargs`` reach the SB3 constructor.
    """
    import torch  # lazy: an optional extra, needed only here

    if algo not in ("ppo", "sac"):
        raise ValueError(f"algo={algo!r}: allowed 'ppo' or 'sac'")
    acts = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}
    if activation not in acts:
        raise ValueError(f"activation={activation!r}: allowed {sorted(acts)}")
    arch = [int(k) for k in net_arch]
    if not arch or min(arch) < 1:
        raise ValueError(f"net_arch={net_arch!r}: allowed a non-empty sequence of positive widths")
    pk = {"activation_fn": acts[activation], "log_std_init": float(log_std_init)}
    pk["net_arch"] = dict(pi=arch, vf=arch) if algo == "ppo" else dict(pi=arch, qf=arch)
    if phase_grid is not None:
        from .features import PhaseGridFeatures  # lazy: imports torch

        if not (isinstance(phase_grid, (tuple, list)) and len(phase_grid) == 2):
            raise ValueError(f"phase_grid={phase_grid!r}: allowed None or (nodes, features)")
        pk["features_extractor_class"] = PhaseGridFeatures
        pk["features_extractor_kwargs"] = {"nodes": phase_grid[0], "features": phase_grid[1]}
    venv = make_sb3_vec_env(1, seed=seed, info_keys=(), **env_kwargs)
    return algo_class(algo)("MlpPolicy", venv, seed=seed, device="cpu", verbose=0, policy_kwargs=pk,
                            **model_kwargs)


def actor_output(policy, obs_t):
    """``(m, kind)``: the differentiable deterministic action of an SB3 policy on the tensor
    ``obs_t`` before the env's clipping; ``kind`` "mean" (an unbounded Gaussian mean, PPO/A2C) or
    "squashed" (already in [-1, 1], SAC's ``tanh``)."""
    # lazy: an optional extra, needed only here
    from stable_baselines3.common.policies import ActorCriticPolicy

    if isinstance(policy, ActorCriticPolicy):
        if getattr(policy, "use_sde", False) or getattr(policy, "squash_output", False):
            raise ValueError("actor_output: PPO students with gSDE or squashed output are not supported")
        features = policy.extract_features(obs_t, policy.pi_features_extractor)
        return policy.action_net(policy.mlp_extractor.forward_actor(features)), "mean"
    actor = getattr(policy, "actor", None)
    if actor is None:
        raise TypeError(f"actor_output: unsupported policy {type(policy).__name__} (PPO or SAC MlpPolicy)")
    return actor(obs_t, deterministic=True), "squashed"


def _loss(m, kind, y, lo: float = -1.0, hi: float = 1.0):
    """Squared error of the deterministic action ``m`` against labels ``y`` (both (n, 1));
    one-sided at the action bounds for an unbounded mean (the env clips it)."""
    return _loss_rows(m, kind, y, lo, hi).mean()


def _regret_rows(m, kind, levels, Q, scale):
    """Per-row cost-to-go regret of the action ``clip(m)``: ``Q(a) - min_j Q_j`` with ``Q(a)``
    the piecewise-linear interpolation of the levels' costs ``Q (n, L)`` (``levels`` ascending),
    over ``scale``; plus ``(|m| - 1)^2`` beyond the bounds (the env clips there)."""
    import torch  # lazy: an optional extra, needed only here

    a = torch.clamp(m, -1.0, 1.0)[:, 0]
    j = torch.clamp(torch.searchsorted(levels, a.detach().contiguous()) - 1, 0, levels.numel() - 2)
    l0, l1 = levels[j], levels[j + 1]
    rows = torch.arange(len(a))
    q0, q1 = Q[rows, j], Q[rows, j + 1]
    qa = q0 + (a - l0) / (l1 - l0) * (q1 - q0)
    out = (qa - Q.min(1).values) / scale
    if kind == "mean":
        out = out + torch.relu(m[:, 0].abs() - 1.0) ** 2
    return out[:, None]


def fit_actor(model, obs: np.ndarray, actions: np.ndarray, *, epochs: int = 10, batch_size: int = 512,
              lr: float = 1e-3, seed: int = 0, weights: np.ndarray | None = None,
              costs: np.ndarray | None = None, levels: np.ndarray | None = None,
              lr_schedule: str = "constant") -> float:
    """Fit ``model``'s deterministic action to ``actions`` on ``obs`` (Adam, minibatches, in place).

    Parameters
    ----------
    model : SB3 PPO or SAC model
    obs : ndarray (n, obs_dim)
    actions : ndarray (n,) or (n, 1)
        Normalized labels in [-1, 1].
    epochs, batch_size, lr : training settings (a fresh Adam each call).
    lr_schedule : {"constant", "cosine"}
        The learning rate over the call's minibatch steps: ``lr`` throughout, or cosine-annealed
        from ``lr`` to 0 (``torch.optim.lr_scheduler.CosineAnnealingLR``).
    seed : int
        Seeds the minibatch order.
    weights : ndarray (n,), optional
        Per-sample weights (default equal).
    costs, levels : ndarray (n, L) and (L,), optional
        Cost-to-go of each level from each state (a DP's one-step lookahead, `dp_costs`):
        the loss is then the regret of the student's action (AggreVaTe, Ross & Bagnell 2014),
        ``Q(a) - min_j Q_j`` with ``Q(a)`` interpolated linearly between the levels, over the
        mean spread ``mean(max_j Q - min_j Q)``; ``actions`` are then only checked. States
        where every level costs the same give no gradient: the fit spends its capacity where
        the choice matters.

    Returns
    -------
    float
        The mean loss over the last epoch.
    """
    import torch  # lazy: an optional extra, needed only here

    for name, val, low in (("epochs", epochs, 1), ("batch_size", batch_size, 1)):
        if not (isinstance(val, (int, np.integer)) and val >= low):
            raise ValueError(f"{name}={val!r}: allowed an integer >= {low}")
    if lr_schedule not in ("constant", "cosine"):
        raise ValueError(f"lr_schedule={lr_schedule!r}: allowed 'constant' or 'cosine'")
    obs = np.asarray(obs, dtype=np.float32)
    y = np.asarray(actions, dtype=np.float32).reshape(-1, 1)
    if obs.ndim != 2 or len(obs) != len(y) or len(obs) == 0:
        raise ValueError(f"obs {obs.shape} and actions {y.shape} must be non-empty with one row each")
    if not (np.isfinite(obs).all() and np.isfinite(y).all() and np.abs(y).max() <= 1.0):
        raise ValueError("obs and actions must be finite, actions in [-1, 1]")
    policy = model.policy
    policy.set_training_mode(True)
    params = [p for name, p in policy.named_parameters()
              if not name.startswith(("value_net", "mlp_extractor.value_net", "critic", "vf_", "log_std"))]
    opt = torch.optim.Adam(params, lr=lr)
    sched = None
    if lr_schedule == "cosine":
        sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, epochs * -(-len(obs) // batch_size))
    X, Y = torch.as_tensor(obs), torch.as_tensor(y)
    Qt = Lt = None
    if costs is not None:
        costs = np.asarray(costs, dtype=np.float64)
        lv = np.asarray(levels, dtype=np.float64).ravel()
        if costs.shape != (len(obs), lv.size) or lv.size < 2 or not np.all(np.diff(lv) > 0):
            raise ValueError(f"costs {costs.shape} must be (n, L) for L >= 2 ascending levels, got "
                             f"levels {lv.shape}")
        if not np.isfinite(costs).all():
            raise ValueError("costs must be finite")
        spread = float(np.mean(costs.max(1) - costs.min(1)))
        scale = spread if spread > 0 else 1.0
        Qt, Lt = torch.as_tensor(costs, dtype=torch.float32), torch.as_tensor(lv, dtype=torch.float32)
    W = None if weights is None else torch.as_tensor(np.asarray(weights, dtype=np.float32).reshape(-1, 1))
    rng = np.random.default_rng(seed)
    last = float("nan")
    for _ in range(epochs):
        perm = rng.permutation(len(X))
        tot, cnt = 0.0, 0
        for s in range(0, len(X), batch_size):
            idx = torch.as_tensor(perm[s:s + batch_size])
            m, kind = actor_output(policy, X[idx])
            err = (_loss_rows(m, kind, Y[idx]) if Qt is None
                   else _regret_rows(m, kind, Lt, Qt[idx], scale))
            loss = err.mean() if W is None else (err * W[idx]).sum() / W[idx].sum()
            opt.zero_grad()
            loss.backward()
            opt.step()
            if sched is not None:
                sched.step()
            tot += loss.item() * len(idx)
            cnt += len(idx)
        last = tot / cnt
    policy.set_training_mode(False)
    return last


def _loss_rows(m, kind, y, lo: float = -1.0, hi: float = 1.0):
    """Per-row squared errors of `_loss`."""
    import torch  # lazy: an optional extra, needed only here

    err = m - y
    if kind == "mean":
        err = torch.where(y >= hi, torch.clamp(err, max=0.0), err)
        err = torch.where(y <= lo, torch.clamp(err, min=0.0), err)
    return err ** 2


def dp_costs(value):
    """``costs(obs) -> (levels, Q)``: the one-step lookahead costs of a DP value function
    ([`analysis.optimal_control.ValueFunction.lookahead`][analysis.optimal_control.ValueFunction.lookahead], the controller of
    [`agents.controllers.MinimumTime`][agents.controllers.MinimumTime]/``MinimumEffort``'s ``value[0]`` for suppress) at the
    observed states, levels ascending, for the cost-to-go loss of `fit_actor`."""
    lv = np.asarray(value.control.levels, dtype=np.float64)
    order = np.argsort(lv)
    M = value.control.M

    def costs(obs):
        obs = np.asarray(obs, dtype=np.float64)
        k = slice_of(np.arctan2(obs[:, 3], obs[:, 2]), M)
        vals, _ = value.lookahead(obs[:, 0], obs[:, 1], k)
        return lv[order], vals[:, order]

    return costs


def _student_actions(model, obs):
    a, _ = model.predict(np.asarray(obs, dtype=np.float32), deterministic=True)
    return np.clip(np.asarray(a, dtype=np.float64).reshape(len(obs)), -1.0, 1.0)


def _mean_regret(levels, Q, a):
    """Mean cost-to-go regret of actions ``a`` (linear interpolation between the levels)."""
    qa = np.array([np.interp(ai, levels, qi) for ai, qi in zip(np.clip(a, -1, 1), Q)])
    return float(np.mean(qa - Q.min(1))) if len(Q) else float("nan")


def agreement(a, b, tol: float = 0.5) -> float:
    """Share of rows where two normalized actions differ by at most ``tol``."""
    a, b = np.asarray(a, dtype=np.float64).ravel(), np.asarray(b, dtype=np.float64).ravel()
    return float(np.mean(np.abs(a - b) <= tol)) if a.size else float("nan")


@dataclass
class DAggerResult:
    """The trained ``model``, the aggregated data and one history row per iteration
    (``iteration, beta, new_samples, samples, agreement, mean_abs_error, loss, seconds``)."""

    model: object
    obs: np.ndarray
    actions: np.ndarray
    history: list = field(default_factory=list)
    wall_s: float = 0.0


def _teacher_fn(teacher):
    pol = as_policy(teacher)
    return lambda obs: np.clip(np.asarray(pol(np.asarray(obs, dtype=np.float32)),
                                          dtype=np.float64).reshape(len(obs)), -1.0, 1.0)


def collect(teacher, model, env_kwargs: dict, *, beta: float, n_envs: int, periods: float, seed: int,
            learner_states: Callable | None = None, reset_options=None, progress: bool = False):
    """One DAgger rollout: ``(obs, teacher_actions, student_actions)`` at every visited state where
    the learner acts (``learner_states``), the mixture policy (teacher with probability ``beta``
    per env and step) driving ``n_envs`` envs for ``periods`` periods (env i seeded ``seed + i``;
    the mixture draws seeded ``seed``). ``reset_options``: the env's reset options (``x0``,
    ``v0``, ...), or a function of ``seed`` returning them (default: the env's start box)."""
    if not 0.0 <= beta <= 1.0:
        raise ValueError(f"beta={beta!r}: allowed 0 <= beta <= 1")
    teach = _teacher_fn(teacher)
    venv = DoubleWellVectorEnv(n_envs, **{**env_kwargs, "max_periods": periods})
    opts = reset_options(seed) if callable(reset_options) else reset_options
    obs, _ = venv.reset(seed=seed, options=opts)
    rng = np.random.default_rng(seed)
    O, A, S = [], [], []
    it = range(venv.max_steps)
    if progress:
        from tqdm.auto import tqdm  # lazy: progress bars only

        it = tqdm(it, desc=f"rollout beta={beta:.2g}", unit="step", leave=False)
    for _ in it:
        a_t = teach(obs)
        a_s = _student_actions(model, obs) if beta < 1.0 else a_t
        learn = np.ones(n_envs, bool) if learner_states is None else np.asarray(learner_states(obs), bool)
        use_s = learn & (rng.random(n_envs) >= beta)
        O.append(obs[learn].astype(np.float32))
        A.append(a_t[learn])
        S.append(a_s[learn])
        act = np.where(use_s, a_s, a_t)
        obs, _, _, _, _ = venv.step(act[:, None].astype(np.float32))
    return np.concatenate(O), np.concatenate(A), np.concatenate(S)


def dagger(teacher, model, env_kwargs: dict, *, iterations: int = 4, beta_decay: float = 0.0,
           n_envs: int = 64, periods: float = 40.0, seed: int = 0, mirror: Callable | None = None,
           learner_states: Callable | None = None, costs: Callable | None = None,
           reset_options=None, epochs: int = 10, batch_size: int = 512,
           lr: float = 1e-3, lr_schedule: str = "constant", agree_tol: float = 0.5,
           progress: bool = True, callback: Callable | None = None) -> DAggerResult:
    """Train ``model``'s actor to imitate ``teacher`` by DAgger (module docstring).

    Parameters
    ----------
    teacher : Controller or policy
        ``a = teacher(obs[n, d])`` normalized actions (or anything with SB3's ``predict``).
    model : SB3 PPO or SAC model
        The student (`make_student`), trained in place.
    env_kwargs : dict
        ``DoubleWell-v0`` arguments of the rollouts (task included; ``max_periods`` is
        ``periods``).
    iterations : int
        DAgger iterations (>= 1); iteration 0 rolls out the teacher alone.
    beta_decay : float
        Iteration i follows the teacher with probability ``beta_decay**i`` per env and step
        (0: the teacher at i = 0, the student alone afterwards).
    n_envs, periods : rollout size per iteration (``n_envs * periods * control_steps_per_period``
        states before the ``learner_states`` filter; twice that with ``mirror``).
    seed : int
        Iteration i rolls out env j seeded ``seed + 10000*(i + 1) + j`` (away from the evaluation
        seeds 1000 + j); the fits are seeded ``seed + i``.
    mirror : callable, optional
        A symmetry of the observations (`point_reflection`): each state's mirror image is
        labelled by the teacher and added too.
    learner_states : callable, optional
        ``obs -> bool[n]``: where the deployed agent uses the learner (default everywhere).
    reset_options : dict or callable, optional
        Reset options of the rollouts, or ``f(rollout_seed) -> options`` (e.g. starts near the
        target, where the teacher's policy is the hardest to fit and matters most).
    costs : callable, optional
        ``obs -> (levels, Q (n, L))`` (`dp_costs`): fit the cost-to-go regret of the
        student's action instead of the squared error to the teacher's (AggreVaTe-style, see
        `fit_actor`); the teacher should be that DP's policy.
    epochs, batch_size, lr, lr_schedule : settings of `fit_actor` per iteration.
    agree_tol : float
        Action difference counted as agreement.
    callback : callable, optional
        ``callback(iteration, model, row)`` after each iteration's fit (e.g. an evaluation).

    Returns
    -------
    DAggerResult
    """
    if not (isinstance(iterations, (int, np.integer)) and iterations >= 1):
        raise ValueError(f"iterations={iterations!r}: allowed an integer >= 1")
    if not 0.0 <= beta_decay <= 1.0:
        raise ValueError(f"beta_decay={beta_decay!r}: allowed 0 <= beta_decay <= 1")
    t_all = time.perf_counter()
    teach = _teacher_fn(teacher)
    Xs, Ys, Qs, history = [], [], [], []
    levels = None
    it = range(int(iterations))
    bar = None
    if progress:
        from tqdm.auto import tqdm  # lazy: progress bars only

        bar = tqdm(total=int(iterations), desc="DAgger", unit="iter")
    for i in it:
        t0 = time.perf_counter()
        beta = float(beta_decay) ** i
        obs, a_t, a_s = collect(teacher, model, env_kwargs, beta=beta, n_envs=n_envs, periods=periods,
                                seed=seed + 10000 * (i + 1), learner_states=learner_states,
                                reset_options=reset_options)
        row = {"iteration": i, "beta": beta}
        if beta >= 1.0 and len(obs):  # the teacher drove: score the student on its states
            a_s = _student_actions(model, obs)
        row["agreement"] = agreement(a_s, a_t, agree_tol)
        row["mean_abs_error"] = float(np.mean(np.abs(a_s - a_t))) if len(a_s) else float("nan")
        new = [obs]
        Xs.append(obs)
        Ys.append(a_t)
        if mirror is not None and len(obs):
            mo = np.asarray(mirror(obs), dtype=np.float32)
            keep = np.ones(len(mo), bool) if learner_states is None else np.asarray(learner_states(mo), bool)
            new.append(mo[keep])
            Xs.append(mo[keep])
            Ys.append(teach(mo[keep]))
        if costs is not None:
            for o in new:
                levels, q = costs(o) if len(o) else (levels, np.zeros((0, 0)))
                Qs.append(q)
            if len(obs):
                row["regret"] = _mean_regret(levels, Qs[-len(new)], a_s)
        X, Y = np.concatenate(Xs), np.concatenate(Ys)
        row["new_samples"] = int(sum(len(o) for o in new))
        row["samples"] = int(len(X))
        Q = None if costs is None else np.concatenate([q.reshape(-1, levels.size) for q in Qs])
        row["loss"] = fit_actor(model, X, Y, epochs=epochs, batch_size=batch_size, lr=lr, seed=seed + i,
                                costs=Q, levels=levels, lr_schedule=lr_schedule)
        row["seconds"] = time.perf_counter() - t0
        if callback is not None:
            callback(i, model, row)
        history.append(row)
        if bar is not None:
            bar.set_postfix(agree=f"{row['agreement']:.3f}", loss=f"{row['loss']:.3g}", n=row["samples"])
            bar.update()
    if bar is not None:
        bar.close()
    X, Y = np.concatenate(Xs), np.concatenate(Ys)
    return DAggerResult(model=model, obs=X, actions=Y, history=history, wall_s=time.perf_counter() - t_all)
