"""[`FastPPO`][agents.fast_ppo.FastPPO]: SB3's PPO with a leaner update loop (issue 19).

SB3's ``PPO.train`` spends part of each minibatch outside the networks' arithmetic: copying the
six minibatch arrays out of the rollout buffer into new tensors, building a
``torch.distributions`` object, inverting the tanh squash of the stored actions and its log-det
correction (constants of the rollout, recomputed every minibatch), and a Python sync per logged
scalar. On the kit's jump configuration (2048-row minibatches, 64x64 networks, one core) that is
a small part, the networks' forward and backward dominate: ``FastPPO.train`` took 3-11% less
time than ``PPO.train`` on the same rollout (issue 19). It computes the same update with those
constants hoisted out of the minibatch loop:

* the rollout buffer is flattened exactly as ``RolloutBuffer.get`` does and turned into tensors
  once per update; each minibatch is an index into them (the same ``np.random.permutation`` per
  epoch as SB3, so the same minibatches for the same seed);
* the Gaussian log-likelihood is written out (``torch.distributions.Normal.log_prob``'s formula),
  for the two continuous distributions PPO uses, ``DiagGaussianDistribution`` and
  ``StateDependentNoiseDistribution`` (gSDE, with or without the tanh bijector; for the bijector
  the inverse-tanh of the actions and the squash correction are computed once per update);
* the losses, the advantage normalization, the clipping, ``target_kl``'s early stop, the
  gradient clipping and the optimizer step are SB3's, in SB3's order, and the logged values are
  the same statistics.

Anything else (discrete or dict spaces, other distributions, a custom rollout buffer) falls back
to SB3's ``PPO.train`` unchanged. A model trained with ``FastPPO`` is an SB3 PPO model: it is
saved and loaded by ``PPO.save`` / ``PPO.load``. The equivalence is tested: from the same state
and rollout, one ``FastPPO.train`` and one ``PPO.train`` give the same parameters to float32
rounding (``tests/agents/test_fast_ppo.py``), for each supported distribution.
"""

from __future__ import annotations

import math

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.distributions import DiagGaussianDistribution, StateDependentNoiseDistribution
from stable_baselines3.common.utils import explained_variance
from torch.nn import functional as F

_BUFFER_FIELDS = ("observations", "actions", "values", "log_probs", "advantages", "returns")
_LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))


def lean_supported(model) -> bool:
    """Whether [`FastPPO`][agents.fast_ppo.FastPPO]'s lean update applies to ``model`` (Box
    observations and actions, a plain ``RolloutBuffer``, a diagonal Gaussian or gSDE action
    distribution); otherwise it runs SB3's ``PPO.train``."""
    return (isinstance(model.action_space, spaces.Box)
            and isinstance(model.observation_space, spaces.Box)
            and type(model.rollout_buffer) is RolloutBuffer
            and isinstance(model.policy.action_dist, (DiagGaussianDistribution, StateDependentNoiseDistribution)))


class FastPPO(PPO):
    """SB3's ``PPO`` with the same update computed with less overhead per minibatch (the module
    docstring says what changes); every argument is ``PPO``'s."""

    def train(self) -> None:
        """One PPO update on the collected rollout: SB3's ``PPO.train``, leaner (module docstring)."""
        if not lean_supported(self):
            return super().train()
        policy = self.policy
        policy.set_training_mode(True)
        self._update_learning_rate(policy.optimizer)
        clip_range = self.clip_range(self._current_progress_remaining)
        clip_range_vf = None if self.clip_range_vf is None else self.clip_range_vf(self._current_progress_remaining)

        buf = self.rollout_buffer
        if not buf.generator_ready:  # what RolloutBuffer.get does on its first call
            for name in _BUFFER_FIELDS:
                buf.__dict__[name] = buf.swap_and_flatten(buf.__dict__[name])
            buf.generator_ready = True
        n = buf.buffer_size * buf.n_envs
        obs = th.as_tensor(buf.observations, device=self.device)
        actions = th.as_tensor(buf.actions.astype(np.float32, copy=False), device=self.device)
        old_values, old_log_prob, advantages_all, returns = (
            th.as_tensor(buf.__dict__[k].reshape(n), device=self.device)
            for k in ("values", "log_probs", "advantages", "returns"))

        dist = policy.action_dist
        sde = isinstance(dist, StateDependentNoiseDistribution)
        bijector = dist.bijector if sde else None
        if bijector is not None:  # constants of the rollout: the Gaussian actions and the squash correction
            gaussian_all = bijector.inverse(actions)
            correction_all = th.sum(bijector.log_prob_correction(gaussian_all), dim=1)
        else:
            gaussian_all, correction_all = actions, None
        params = list(policy.parameters())
        batch_size = self.batch_size if self.batch_size is not None else n

        entropy_losses, pg_losses, value_losses, clip_fractions = [], [], [], []
        continue_training = True
        for epoch in range(self.n_epochs):
            approx_kl_divs = []
            indices = np.random.permutation(n)  # RolloutBuffer.get's draw, one per epoch
            for start in range(0, n, batch_size):
                idx = th.from_numpy(indices[start:start + batch_size])
                features = policy.extract_features(obs[idx])
                if policy.share_features_extractor:
                    latent_pi, latent_vf = policy.mlp_extractor(features)
                else:
                    latent_pi = policy.mlp_extractor.forward_actor(features[0])
                    latent_vf = policy.mlp_extractor.forward_critic(features[1])
                mean = policy.action_net(latent_pi)
                values = policy.value_net(latent_vf).flatten()
                if sde:
                    latent_sde = latent_pi if dist.learn_features else latent_pi.detach()
                    scale = th.sqrt(th.mm(latent_sde ** 2, dist.get_std(policy.log_std) ** 2) + dist.epsilon)
                else:
                    scale = th.ones_like(mean) * policy.log_std.exp()
                log_scale = scale.log()
                x = gaussian_all[idx]
                # torch.distributions.Normal.log_prob, summed over the action dimensions
                log_prob = (-((x - mean) ** 2) / (2 * scale ** 2) - log_scale - _LOG_SQRT_2PI).sum(dim=1)
                if bijector is not None:
                    log_prob = log_prob - correction_all[idx]
                    entropy = None
                else:  # Normal.entropy, summed over the action dimensions
                    entropy = (0.5 + _LOG_SQRT_2PI + log_scale).sum(dim=1)

                advantages = advantages_all[idx]
                if self.normalize_advantage and len(advantages) > 1:
                    advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
                log_ratio = log_prob - old_log_prob[idx]
                ratio = th.exp(log_ratio)
                policy_loss_1 = advantages * ratio
                policy_loss_2 = advantages * th.clamp(ratio, 1 - clip_range, 1 + clip_range)
                policy_loss = -th.min(policy_loss_1, policy_loss_2).mean()
                if clip_range_vf is None:
                    values_pred = values
                else:
                    old = old_values[idx]
                    values_pred = old + th.clamp(values - old, -clip_range_vf, clip_range_vf)
                value_loss = F.mse_loss(returns[idx], values_pred)
                entropy_loss = -th.mean(-log_prob) if entropy is None else -th.mean(entropy)
                loss = policy_loss + self.ent_coef * entropy_loss + self.vf_coef * value_loss

                with th.no_grad():
                    approx_kl_div = th.mean((ratio - 1) - log_ratio)
                    pg_losses.append(policy_loss.detach())
                    value_losses.append(value_loss.detach())
                    entropy_losses.append(entropy_loss.detach())
                    clip_fractions.append(th.mean((th.abs(ratio - 1) > clip_range).float()))
                approx_kl_divs.append(approx_kl_div)
                if self.target_kl is not None and approx_kl_div.item() > 1.5 * self.target_kl:
                    continue_training = False
                    if self.verbose >= 1:
                        print(f"Early stopping at step {epoch} due to reaching max kl: {approx_kl_div.item():.2f}")
                    break

                policy.optimizer.zero_grad()
                loss.backward()
                th.nn.utils.clip_grad_norm_(params, self.max_grad_norm)
                policy.optimizer.step()

            self._n_updates += 1
            if not continue_training:
                break

        explained_var = explained_variance(buf.values.flatten(), buf.returns.flatten())

        def _mean(xs):
            return float(th.stack(xs).double().mean()) if xs else float("nan")

        self.logger.record("train/entropy_loss", _mean(entropy_losses))
        self.logger.record("train/policy_gradient_loss", _mean(pg_losses))
        self.logger.record("train/value_loss", _mean(value_losses))
        self.logger.record("train/approx_kl", _mean(approx_kl_divs))
        self.logger.record("train/clip_fraction", _mean(clip_fractions))
        self.logger.record("train/loss", loss.item())
        self.logger.record("train/explained_variance", explained_var)
        if hasattr(policy, "log_std"):
            self.logger.record("train/std", th.exp(policy.log_std).mean().item())
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/clip_range", clip_range)
        if clip_range_vf is not None:
            self.logger.record("train/clip_range_vf", clip_range_vf)
