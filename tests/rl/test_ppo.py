"""SyncFreePPO and GraphedPPO compute the update of RSL-RL 5.5's PPO (the reference).

The GraphedPPO comparison needs CUDA; ``python tests/rl/test_ppo.py`` runs it without pytest (the
device machine has no pytest)."""

import copy

import pytest
import torch
from rsl_rl.algorithms import PPO
from rsl_rl.models import MLPModel
from rsl_rl.storage import RolloutStorage
from tensordict import TensorDict

from warp_humanoid.rl.ppo import GraphedPPO, SyncFreePPO, keep_normalizer_buffers

N_ENVS, N_STEPS, N_OBS, N_CRITIC, N_ACT = 64, 6, 11, 13, 5


def negate_mirror(env, obs=None, actions=None):
    """A stand-in mirror for the test: the negated sample, appended (same shapes as the real one)."""
    out_obs = None if obs is None else torch.cat([obs, -obs], dim=0)
    out_act = None if actions is None else torch.cat([actions, -actions], dim=0)
    return out_obs, out_act


def make_obs(gen: torch.Generator, device: str = "cpu") -> TensorDict:
    return TensorDict({"policy": torch.randn(N_ENVS, N_OBS, generator=gen),
                       "critic": torch.randn(N_ENVS, N_CRITIC, generator=gen)}, batch_size=[N_ENVS]).to(device)


def make_algorithm(cls, symmetry: bool, schedule: str, seed: int = 0, device: str = "cpu"):
    torch.manual_seed(seed)
    obs = make_obs(torch.Generator().manual_seed(1), device)
    groups = {"actor": ["policy"], "critic": ["critic"]}
    actor = MLPModel(obs, groups, "actor", N_ACT, hidden_dims=(32, 32), activation="relu", obs_normalization=True,
                     distribution_cfg={"class_name": "GaussianDistribution", "init_std": 0.5})
    critic = MLPModel(obs, groups, "critic", 1, hidden_dims=(32, 32), activation="relu", obs_normalization=True)
    storage = RolloutStorage("rl", N_ENVS, N_STEPS, obs, [N_ACT], device)
    sym = ({"env": None, "data_augmentation_func": negate_mirror, "use_data_augmentation": True,
            "use_mirror_loss": False, "mirror_loss_coeff": 0.0} if symmetry else None)
    # a large learning rate and a small desired KL, so the adaptive rule moves the rate both ways
    return cls(actor, critic, storage, num_learning_epochs=3, num_mini_batches=4, learning_rate=3e-3,
               schedule=schedule, desired_kl=0.004, symmetry_cfg=sym, device=device)


def train(alg, iterations: int) -> list[dict]:
    """Random rollouts (same random numbers for every algorithm) followed by ``alg.update()``."""
    gen, dev = torch.Generator().manual_seed(7), alg.device
    history = []
    for it in range(iterations):
        torch.manual_seed(100 + it)  # action sampling and mini-batch permutation
        obs = make_obs(gen, dev)
        for _ in range(N_STEPS):
            with torch.inference_mode():  # as RSL-RL's runner collects
                alg.act(obs)
                obs = make_obs(gen, dev)
                rewards = torch.randn(N_ENVS, generator=gen).to(dev)
                dones = (torch.rand(N_ENVS, generator=gen) < 0.1).float().to(dev)
                alg.process_env_step(obs, rewards, dones, {"time_outs": torch.zeros(N_ENVS, device=dev)})
        with torch.inference_mode():
            alg.compute_returns(obs)
        losses = alg.update()
        history.append({**losses, "lr": alg.learning_rate})
    return history


def params(alg) -> list[torch.Tensor]:
    return [p.detach().clone() for p in list(alg.actor.parameters()) + list(alg.critic.parameters())]


def assert_same_training(cls, symmetry: bool, schedule: str, device: str = "cpu") -> None:
    """``cls`` and RSL-RL's PPO, from the same weights on the same rollouts, agree after 4 updates.

    On CUDA the reference's Adam is swapped for the capturable variant GraphedPPO steps with (same
    rule, other float32 arithmetic: step count and bias correction as device tensors), so that the
    test measures the capture and replay, not the two Adam implementations. On one H200 against
    the stock Adam (2026-12-20) the fixed-schedule case ended 2 of 352 weights 1.7e-4 apart
    (5.5e-3 relative) while its losses agreed within 1e-3; on the CPU, weights perturbed by 1e-7
    stay within 1.5e-7 over the same 4 updates, so roundoff of the inputs does not explain it.
    Tolerance: 1e-4 relative on the CPU; 1e-3 on CUDA (not yet run on a GPU with this reference)."""
    rel, atol = (1e-4, 1e-5) if device == "cpu" else (1e-3, 1e-4)
    ref, ours = make_algorithm(PPO, symmetry, schedule, device=device), make_algorithm(cls, symmetry, schedule,
                                                                                        device=device)
    if device != "cpu":
        ref.optimizer = torch.optim.Adam([p for g in ref.optimizer.param_groups for p in g["params"]],
                                         lr=ref.learning_rate, capturable=True)
    for a, b in zip(params(ref), params(ours)):
        assert torch.equal(a, b)
    h_ref, h_ours = train(ref, 4), train(ours, 4)
    lrs = [h["lr"] for h in h_ref]
    if schedule == "adaptive":
        assert len(set(lrs)) > 1, "the test must exercise the adaptive learning rate"
    for r, o in zip(h_ref, h_ours):
        assert r.keys() == o.keys()
        for key in r:
            assert o[key] == pytest.approx(r[key], rel=rel, abs=atol / 10), key
    for a, b in zip(params(ref), params(ours)):
        torch.testing.assert_close(b, a, rtol=rel, atol=atol)


@pytest.mark.parametrize("symmetry,schedule", [(False, "adaptive"), (True, "adaptive"), (False, "fixed")])
def test_sync_free_update_matches_rsl_rl(symmetry, schedule):
    assert_same_training(SyncFreePPO, symmetry, schedule)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA GPU")
@pytest.mark.parametrize("symmetry,schedule", [(False, "adaptive"), (True, "adaptive"), (False, "fixed")])
def test_cuda_graph_update_matches_rsl_rl(symmetry, schedule):
    assert_same_training(GraphedPPO, symmetry, schedule, device="cuda")


def test_cuda_graph_update_needs_cuda():
    with pytest.raises(ValueError, match="needs a CUDA device"):
        make_algorithm(GraphedPPO, False, "adaptive")


def test_normalizer_update_keeps_buffer_memory():
    """What a captured graph reads must stay where it was: RSL-RL rebinds the normalizer's std."""
    alg = make_algorithm(PPO, False, "adaptive")
    norm = alg.actor.obs_normalizer
    kept = {name: buf for name, buf in norm.named_buffers()}
    obs = make_obs(torch.Generator().manual_seed(3))
    reference = copy.deepcopy(alg.actor)
    reference.update_normalization(obs)
    with keep_normalizer_buffers(alg.actor, alg.critic):
        alg.actor.update_normalization(obs)
    for name, buf in norm.named_buffers():
        assert buf is kept[name], name
        torch.testing.assert_close(buf, dict(reference.obs_normalizer.named_buffers())[name], rtol=0, atol=0)
    assert not torch.equal(norm.std, torch.ones_like(norm.std)), "the update must have changed the std"


def test_checkpoints_load_into_either_class():
    ours = make_algorithm(SyncFreePPO, False, "adaptive")
    train(ours, 2)
    saved = copy.deepcopy(ours.save())
    assert isinstance(saved["optimizer_state_dict"]["param_groups"][0]["lr"], float)

    ref = make_algorithm(PPO, False, "adaptive", seed=3)
    ref.load(saved, None, strict=True)
    assert ref.learning_rate == pytest.approx(ours.learning_rate)

    back = make_algorithm(SyncFreePPO, False, "adaptive", seed=5)
    back.load(ref.save(), None, strict=True)
    assert back.learning_rate == pytest.approx(ours.learning_rate)
    assert back.optimizer.param_groups[0]["lr"] is back._lr  # still the tensor the update adapts
    h1, h2 = train(back, 1), train(ours, 1)
    assert h1[0]["value"] == pytest.approx(h2[0]["value"], rel=1e-4)
    for a, b in zip(params(ours), params(back)):
        torch.testing.assert_close(b, a, rtol=1e-4, atol=1e-5)


def test_rejects_optimizers_without_tensor_learning_rate():
    obs = make_obs(torch.Generator().manual_seed(1))
    groups = {"actor": ["policy"], "critic": ["critic"]}
    actor = MLPModel(obs, groups, "actor", N_ACT, distribution_cfg={"class_name": "GaussianDistribution"})
    critic = MLPModel(obs, groups, "critic", 1)
    with pytest.raises(ValueError, match="optimizer 'adam'"):
        SyncFreePPO(actor, critic, RolloutStorage("rl", N_ENVS, N_STEPS, obs, [N_ACT], "cpu"), optimizer="sgd")


if __name__ == "__main__":
    for symmetry, schedule in [(False, "adaptive"), (True, "adaptive"), (False, "fixed")]:
        assert_same_training(SyncFreePPO, symmetry, schedule, device="cuda")
        assert_same_training(GraphedPPO, symmetry, schedule, device="cuda")
        print(f"cuda: SyncFreePPO and GraphedPPO match PPO (symmetry={symmetry}, schedule={schedule})")
