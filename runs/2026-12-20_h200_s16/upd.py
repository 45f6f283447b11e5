"""Torch-only timing of one fast-preset PPO update on the GPU: RSL-RL PPO vs SyncFreePPO vs GraphedPPO.
Sizes of wbc_varying's fast preset: 4096 worlds x 6 steps, obs 56/72, 14 actions, 256x256 MLPs,
5 epochs x 4 mini-batches, symmetry augmentation (a stand-in mirror: the negated sample)."""
import sys, time, torch
sys.path.insert(0, ".")
DEV = sys.argv[1] if len(sys.argv) > 1 else "cuda"
sync = torch.cuda.synchronize if DEV == "cuda" else (lambda: None)
NREP = 10 if DEV == "cuda" else 2
import tests.test_ppo as T
T.N_ENVS, T.N_STEPS, T.N_OBS, T.N_CRITIC, T.N_ACT = 4096, 6, 56, 72, 14
from rsl_rl.algorithms import PPO
from rsl_rl.models import MLPModel
from rsl_rl.storage import RolloutStorage
from warp_humanoid.ppo import SyncFreePPO, GraphedPPO

def make(cls):
    torch.manual_seed(0)
    obs = T.make_obs(torch.Generator().manual_seed(1), DEV)
    g = {"actor": ["policy"], "critic": ["critic"]}
    a = MLPModel(obs, g, "actor", T.N_ACT, hidden_dims=(256, 256), activation="relu", obs_normalization=True,
                 distribution_cfg={"class_name": "GaussianDistribution", "init_std": 0.5})
    c = MLPModel(obs, g, "critic", 1, hidden_dims=(256, 256), activation="relu", obs_normalization=True)
    st = RolloutStorage("rl", T.N_ENVS, T.N_STEPS, obs, [T.N_ACT], DEV)
    sym = {"env": None, "data_augmentation_func": T.negate_mirror, "use_data_augmentation": True,
           "use_mirror_loss": False, "mirror_loss_coeff": 0.0}
    return cls(a, c, st, num_learning_epochs=5, num_mini_batches=4, learning_rate=1e-3, schedule="adaptive",
               desired_kl=0.02, entropy_coef=0.005, value_loss_coef=1.0, max_grad_norm=1.0, symmetry_cfg=sym, device=DEV)

for cls in (PPO, SyncFreePPO) + ((GraphedPPO,) if DEV == "cuda" else ()):
    alg = make(cls)
    T.train(alg, 3 if DEV == "cuda" else 1)  # warm-up (GraphedPPO captures here)
    times = []
    for i in range(NREP):
        gen = torch.Generator().manual_seed(50 + i)
        obs = T.make_obs(gen, DEV)
        for _ in range(T.N_STEPS):
            with torch.inference_mode():
                alg.act(obs); obs = T.make_obs(gen, DEV)
                alg.process_env_step(obs, torch.randn(T.N_ENVS, device=DEV), torch.zeros(T.N_ENVS, device=DEV),
                                     {"time_outs": torch.zeros(T.N_ENVS, device=DEV)})
        with torch.inference_mode(): alg.compute_returns(obs)
        sync(); t = time.perf_counter()
        alg.update(); sync(); times.append(time.perf_counter() - t)
    times.sort()
    print(f"UPDATE {cls.__name__}: median {times[len(times)//2]*1e3:.1f} ms, min {times[0]*1e3:.1f}, max {times[-1]*1e3:.1f} ms ({NREP} updates)", flush=True)
