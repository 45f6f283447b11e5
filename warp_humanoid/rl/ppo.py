"""RSL-RL 5.5's PPO with an update that does not wait on the GPU inside its mini-batch loop.

Why: with the ``fast`` preset (6-step rollouts) the PPO update is about half of every training
iteration on an H100/H200 (docs/performance.md), although its mini-batches (12 288 samples with
the mirror images, two 256x256 MLPs) should take the GPU well under a millisecond each (an
estimate from their size). RSL-RL's ``PPO.update`` stops the host at least five times per
mini-batch step: four ``.item()`` calls to accumulate the losses and the comparison of the
adaptive schedule's KL mean with a Python float. Each stop drains the launch queue, so host-side
launch work and GPU work never overlap.

Finding (one NVIDIA H200, docs/performance.md): ``SyncFreePPO`` is no faster (0.195 s per update
against RSL-RL's 0.194 s), so the host waits are not what makes the update slow; the many small
launches per mini-batch step are. ``GraphedPPO`` below replays each mini-batch step as one CUDA
graph, which cut the update to 0.029 s per iteration on the same kind of card.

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
formula (``tests/rl/test_ppo.py`` checks parameters, losses and learning rate against ``PPO.update``).
Checkpoints store the learning rate as a float, so they load into either class.
"""

from __future__ import annotations

import contextlib

import torch
from rsl_rl.algorithms import PPO
from rsl_rl.utils import unpad_trajectories

#: ``PPOPreset.ppo_update`` -> the algorithm's ``class_name`` in an RSL-RL train config
PPO_UPDATES = {"rsl_rl": "PPO", "sync_free": "warp_humanoid.rl.ppo:SyncFreePPO",
               "cuda_graph": "warp_humanoid.rl.ppo:GraphedPPO"}

_LR_MIN, _LR_MAX, _LR_FACTOR = 1e-5, 1e-2, 1.5  # RSL-RL 5.5's adaptive-schedule constants


def cuda_graph_unsupported(device: str | torch.device, multi_gpu: bool) -> str | None:
    """Why ``GraphedPPO`` cannot run on ``device`` (``multi_gpu``: data-parallel ranks), or None.
    Shared by the class and by ``training.resolve_ppo_update`` (which ``scripts/train.py`` calls
    before its slow env build)."""
    if torch.device(device).type != "cuda":
        return f"ppo_update 'cuda_graph' needs a CUDA device, got {str(device)!r}; use 'sync_free' or 'rsl_rl'"
    if multi_gpu:
        return "ppo_update 'cuda_graph' does not capture the multi-GPU gradient all-reduce; use 'sync_free'"
    return None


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


@contextlib.contextmanager
def keep_normalizer_buffers(*modules: torch.nn.Module):
    """Keep the memory of every tensor buffer of ``modules`` where it was on entry.

    RSL-RL's ``EmpiricalNormalization.update`` rebinds ``_std`` to a new tensor
    (``self._std = torch.sqrt(self._var)``); a captured CUDA graph keeps reading the old memory,
    so it would normalise with the statistics of capture time. On exit each rebound buffer's new
    value is copied into its old tensor, which is bound again."""
    before = [(m, name, buf) for mod in modules for m in mod.modules() for name, buf in m._buffers.items()
              if buf is not None]
    yield
    for m, name, buf in before:
        now = m._buffers[name]
        if now is not buf:
            if now is None or now.shape != buf.shape or now.dtype != buf.dtype:
                raise RuntimeError(f"buffer {name!r} of {type(m).__name__} changed shape or type; "
                                   "a captured graph cannot follow it")
            buf.copy_(now)
            m._buffers[name] = buf


class GraphedPPO(SyncFreePPO):
    """``SyncFreePPO`` whose mini-batch step — gather, forward, losses, learning-rate rule,
    backward, gradient clipping, Adam — is captured once as a CUDA graph and replayed, so that a
    mini-batch costs two launches (its indices, the graph) instead of several hundred.

    Same update as ``SyncFreePPO`` (and so as RSL-RL's ``PPO``): the same permutation
    (``torch.randperm`` once per update, reused by every epoch, as RSL-RL's generator does), the
    same step function; the first ``WARMUP`` mini-batch steps of the first update run eagerly on a
    side stream (they create Adam's state and cuBLAS's workspace before the capture), the rest are
    replays. CUDA only, one GPU, feed-forward networks.
    """

    WARMUP = 3

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        problem = cuda_graph_unsupported(self.device, self.is_multi_gpu)
        if problem:
            raise ValueError(f"GraphedPPO: {problem}")
        if self.actor.is_recurrent or self.critic.is_recurrent:
            raise ValueError("GraphedPPO needs feed-forward actor and critic (fixed mini-batch shapes)")
        params = [p for group in self.optimizer.param_groups for p in group["params"]]
        self.optimizer = torch.optim.Adam(params, lr=self._lr, capturable=True)
        self._graph: torch.cuda.CUDAGraph | None = None
        self._sums = torch.zeros(4, device=self.device)
        self._static: dict | None = None

    def _bind_storage(self, mini_batch: int) -> None:
        """Fixed-address sources of every mini-batch: the storage's flat views (its buffers are
        allocated once) and copies of what ``compute_returns`` re-allocates (the advantages)."""
        st = self.storage
        self._static = {
            "obs": st.observations.flatten(0, 1), "actions": st.actions.flatten(0, 1),
            "values": st.values.flatten(0, 1), "returns": st.returns.flatten(0, 1),
            "log_prob": st.actions_log_prob.flatten(0, 1),
            "dist": tuple(p.flatten(0, 1) for p in st.distribution_params),
            "advantages": torch.zeros_like(st.advantages.flatten(0, 1)),
            "idx": torch.zeros(mini_batch, dtype=torch.long, device=self.device),
        }
        for key, view in self._static["obs"].items():  # a copy would freeze the graph's inputs
            if view.data_ptr() != st.observations[key].data_ptr():
                raise RuntimeError(f"GraphedPPO: the flat view of storage observation {key!r} is a copy")

    def _step(self) -> None:
        """One mini-batch step on the indices in ``_static['idx']`` (the function the graph holds)."""
        from rsl_rl.storage import RolloutStorage

        s, i = self._static, self._static["idx"]
        batch = RolloutStorage.Batch(observations=s["obs"][i], actions=s["actions"][i], values=s["values"][i],
                                     advantages=s["advantages"][i], returns=s["returns"][i],
                                     old_actions_log_prob=s["log_prob"][i],
                                     old_distribution_params=tuple(p[i] for p in s["dist"]))
        loss, value, surrogate, entropy, sym = self._mini_batch_losses(batch)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(self.actor.parameters(), self.max_grad_norm)
        torch.nn.utils.clip_grad_norm_(self.critic.parameters(), self.max_grad_norm)
        self.optimizer.step()
        self._sums[:3] += torch.stack([value.detach(), surrogate.detach(), entropy.detach()]).float()
        if sym is not None:
            self._sums[3] += sym.detach().float()

    def update(self) -> dict[str, float]:
        st = self.storage
        n = st.num_envs * st.num_transitions_per_env
        if n % self.num_mini_batches:
            raise ValueError(f"GraphedPPO needs equal mini-batches: {n} samples do not split into "
                             f"{self.num_mini_batches}")
        size = n // self.num_mini_batches
        if self._static is None:
            self._bind_storage(size)
        self._static["advantages"].copy_(st.advantages.flatten(0, 1))
        self._sums.zero_()
        order = torch.randperm(n, device=self.device)
        k = 0
        for _ in range(self.num_learning_epochs):
            for b in range(self.num_mini_batches):
                self._static["idx"].copy_(order[b * size:(b + 1) * size])
                if self._graph is not None:
                    self._graph.replay()
                elif k < self.WARMUP:
                    side = torch.cuda.Stream(device=self.device)
                    side.wait_stream(torch.cuda.current_stream(self.device))
                    with torch.cuda.stream(side):
                        self.optimizer.zero_grad(set_to_none=True)
                        self._step()
                    torch.cuda.current_stream(self.device).wait_stream(side)
                else:
                    self.optimizer.zero_grad(set_to_none=True)
                    self._graph = torch.cuda.CUDAGraph()
                    with torch.cuda.graph(self._graph):
                        self._step()
                    self._graph.replay()  # capturing records the step; replaying performs it
                k += 1

        obs = st.observations.flatten(0, 1)
        with keep_normalizer_buffers(self.actor, self.critic):
            self.actor.update_normalization(obs)
            self.critic.update_normalization(obs)
        st.clear()
        means = (self._sums / (self.num_learning_epochs * self.num_mini_batches)).tolist()
        self.learning_rate = float(self._lr)
        losses = {"value": means[0], "surrogate": means[1], "entropy": means[2]}
        if self.symmetry:
            losses["symmetry"] = means[3]
        return losses

    def load(self, loaded_dict: dict, load_cfg: dict | None, strict: bool) -> bool:
        iteration = super().load(loaded_dict, load_cfg, strict)
        self._graph = None  # the optimizer's state tensors were replaced: capture again
        return iteration
