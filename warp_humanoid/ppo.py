"""RSL-RL 5.5's PPO with an update that does not wait on the GPU inside its mini-batch loop.

Why: with the ``fast`` preset (6-step rollouts) the PPO update is about half of every training
iteration on an H100/H200 (docs/performance.md), although its mini-batches (12 288 samples with
the mirror images, two 256x256 MLPs) should take the GPU well under a millisecond each (an
estimate from their size). RSL-RL's ``PPO.update`` stops the host at least five times per
mini-batch step: four ``.item()`` calls to accumulate the losses and the comparison of the
adaptive schedule's KL mean with a Python float. Each stop drains the launch queue, so host-side
launch work and GPU work never overlap.

Measured on one H200 (docs/performance.md, fourteenth session): no faster — 0.195 s per update
against RSL-RL's 0.194 s, and a 10 M-step run took about as long. So the waits are not what makes
the update slow; most likely the several hundred small launches per mini-batch step are (not yet
profiled). This class is the tested base for the next step, one CUDA graph per mini-batch
step (branch ``cuda-graph-ppo``).

``SyncFreePPO`` computes the same update with the host never waiting inside the loop:

* the losses are summed in one device tensor and read once, after the last mini-batch;
* the adaptive learning rate (same rule: divide by 1.5 when KL > 2 x desired, multiply by 1.5
  when 0 < KL < desired / 2, bounded to [1e-5, 1e-2]) is a 0-d device tensor updated with
  ``torch.where`` and handed to a fused Adam, which accepts a tensor learning rate;
* with several GPUs the KL mean is all-reduced and the learning rate broadcast from rank 0 as
  tensors, as RSL-RL does, minus its ``.item()``.

It also sets the actor's action distribution without drawing the sample that RSL-RL draws and
discards (one kernel less, and a random draw cannot be captured in a CUDA graph). Everything
else — mini-batch order, advantage normalisation, symmetry augmentation, clipped value
loss, gradient clipping, observation-normaliser update — is RSL-RL's own code path or the same
formula (``tests/test_ppo.py`` checks parameters, losses and learning rate against ``PPO.update``).
Checkpoints store the learning rate as a float, so they load into either class.
"""

from __future__ import annotations

import torch
from rsl_rl.algorithms import PPO
from rsl_rl.utils import unpad_trajectories

#: ``PPOPreset.ppo_update`` -> the algorithm's ``class_name`` in an RSL-RL train config
PPO_UPDATES = {"rsl_rl": "PPO", "sync_free": "warp_humanoid.ppo:SyncFreePPO"}

_LR_MIN, _LR_MAX, _LR_FACTOR = 1e-5, 1e-2, 1.5  # RSL-RL 5.5's adaptive-schedule constants


class SyncFreePPO(PPO):
    """``rsl_rl.algorithms.PPO`` whose ``update`` keeps losses and learning rate on the device."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        if self.rnd is not None:
            raise ValueError("SyncFreePPO does not implement RND (rnd_cfg); use class_name 'PPO' for it")
        if not isinstance(self.optimizer, torch.optim.Adam) or isinstance(self.optimizer, torch.optim.AdamW):
            raise ValueError(f"SyncFreePPO needs optimizer 'adam' (a fused Adam takes a tensor learning rate), "
                             f"got {type(self.optimizer).__name__}")
        # float32 like the parameters, on their device: the fused Adam reads it there, no host copy
        self._lr = torch.tensor(float(self.learning_rate), dtype=torch.float32, device=self.device)
        params = [p for group in self.optimizer.param_groups for p in group["params"]]
        self.optimizer = torch.optim.Adam(params, lr=self._lr, fused=True)

    # -- the update -------------------------------------------------------------------------------

    def _adapt_learning_rate(self, kl_mean: torch.Tensor) -> None:
        """RSL-RL's adaptive rule on a device tensor (in place, so the fused Adam sees it)."""
        if self.is_multi_gpu:
            torch.distributed.all_reduce(kl_mean, op=torch.distributed.ReduceOp.SUM)
            kl_mean = kl_mean / self.gpu_world_size
        lr = self._lr
        lower = torch.clamp(lr / _LR_FACTOR, min=_LR_MIN)
        higher = torch.clamp(lr * _LR_FACTOR, max=_LR_MAX)
        too_far = kl_mean > self.desired_kl * 2.0
        too_close = (kl_mean < self.desired_kl / 2.0) & (kl_mean > 0.0)
        lr.copy_(torch.where(too_far, lower, torch.where(too_close, higher, lr)))
        if self.is_multi_gpu:
            torch.distributed.broadcast(lr, src=0)

    def _update_action_distribution(self, batch) -> None:
        """The actor's action distribution on the batch, without drawing a sample: RSL-RL calls
        ``actor(..., stochastic_output=True)`` and discards the sample, and a random draw inside a
        CUDA-graph capture is not permitted."""
        actor = self.actor
        obs = batch.observations
        if batch.masks is not None and not actor.is_recurrent:
            obs = unpad_trajectories(obs, batch.masks)
        actor.distribution.update(actor.mlp(actor.get_latent(obs, batch.masks, batch.hidden_states[0])))

    def _mini_batch_losses(self, batch) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor,
                                                  torch.Tensor | None]:
        """Total loss and its parts (value, surrogate, mean entropy, symmetry) of one mini-batch;
        adapts the learning rate from this mini-batch's KL divergence first, as RSL-RL does."""
        n = batch.observations.batch_size[0]
        if self.normalize_advantage_per_mini_batch and batch.advantages.numel() > 1:
            with torch.no_grad():
                batch.advantages = (batch.advantages - batch.advantages.mean()) / (batch.advantages.std() + 1e-8)
        if self.symmetry:
            self.symmetry.augment_batch(batch, n)
        with torch.amp.autocast(device_type=torch.device(self.device).type, enabled=self.use_mixed_precision,
                                dtype=torch.bfloat16):
            self._update_action_distribution(batch)
            log_prob = self.actor.get_output_log_prob(batch.actions)
            values = self.critic(batch.observations, masks=batch.masks, hidden_state=batch.hidden_states[1])
            dist_params = tuple(p[:n] for p in self.actor.output_distribution_params)
            entropy = self.actor.output_entropy[:n].mean()

            if self.desired_kl is not None and self.schedule == "adaptive":
                with torch.no_grad():
                    kl = self.actor.get_kl_divergence(batch.old_distribution_params, dist_params)
                    self._adapt_learning_rate(torch.mean(kl))

            ratio = torch.exp(log_prob - batch.old_actions_log_prob.squeeze(-1))
            adv = batch.advantages.squeeze(-1)
            clipped_ratio = torch.clamp(ratio, 1.0 - self.clip_param, 1.0 + self.clip_param)
            surrogate = torch.max(-adv * ratio, -adv * clipped_ratio).mean()
            if self.use_clipped_value_loss:
                v_clipped = batch.values + (values - batch.values).clamp(-self.clip_param, self.clip_param)
                value = torch.max((values - batch.returns).pow(2), (v_clipped - batch.returns).pow(2)).mean()
            else:
                value = (batch.returns - values).pow(2).mean()
            loss = surrogate + self.value_loss_coef * value - self.entropy_coef * entropy
            sym = None
            if self.symmetry:
                sym = self.symmetry.compute_loss(self.actor, batch, n)
                if self.symmetry.use_mirror_loss:
                    loss = loss + self.symmetry.mirror_loss_coeff * sym
        return loss, value, surrogate, entropy, sym

    def update(self) -> dict[str, float]:
        if self.actor.is_recurrent or self.critic.is_recurrent:
            batches = self.storage.recurrent_mini_batch_generator(self.num_mini_batches, self.num_learning_epochs)
        else:
            batches = self.storage.mini_batch_generator(self.num_mini_batches, self.num_learning_epochs)
        sums = torch.zeros(4, device=self.device)  # value, surrogate, entropy, symmetry
        for batch in batches:
            loss, value, surrogate, entropy, sym = self._mini_batch_losses(batch)
            self.optimizer.zero_grad()
            loss.backward()
            if self.is_multi_gpu:
                self.reduce_parameters()
            torch.nn.utils.clip_grad_norm_(self.actor.parameters(), self.max_grad_norm)
            torch.nn.utils.clip_grad_norm_(self.critic.parameters(), self.max_grad_norm)
            self.optimizer.step()
            sums[:3] += torch.stack([value.detach(), surrogate.detach(), entropy.detach()]).float()
            if sym is not None:
                sums[3] += sym.detach().float()

        obs = self.storage.observations.flatten(0, 1)
        self.actor.update_normalization(obs)
        self.critic.update_normalization(obs)
        self.storage.clear()

        n = self.num_learning_epochs * self.num_mini_batches
        *means, self.learning_rate = torch.cat([sums / n, self._lr.view(1)]).tolist()  # the one wait
        losses = {"value": means[0], "surrogate": means[1], "entropy": means[2]}
        if self.symmetry:
            losses["symmetry"] = means[3]
        return losses

    # -- checkpoints: a float learning rate, so either PPO class loads them ------------------------

    def save(self) -> dict:
        saved = super().save()
        opt = saved["optimizer_state_dict"]
        opt["param_groups"] = [{**g, "lr": float(g["lr"])} for g in opt["param_groups"]]
        return saved

    def load(self, loaded_dict: dict, load_cfg: dict | None, strict: bool) -> bool:
        iteration = super().load(loaded_dict, load_cfg, strict)
        self._lr.fill_(float(self.optimizer.param_groups[0]["lr"]))
        for group in self.optimizer.param_groups:
            group["lr"] = self._lr
        self.learning_rate = float(self._lr)
        return iteration
