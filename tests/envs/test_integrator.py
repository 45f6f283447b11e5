"""EnvConfig.integrator: a bad name is refused in one line before any work; ``train --env
integrator=implicitfast`` reaches the env config; a Warp env built with implicitfast steps the
mujoco_warp model with it, finite, and a few control steps of zero actions at 2.5 ms agree with
C MuJoCo's implicitfast; and at 2.5 ms implicitfast rings the ankle servos less than the model's
Euler (C MuJoCo: the fraction of substeps in which an ankle motor velocity changes sign, under
random PD targets drawn every control period)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import torch

from warp_humanoid.envs.config import EnvConfig, timestep_overrides
from warp_humanoid.envs.integrator import INTEGRATORS, integrator_name
from warp_humanoid.envs.terrain_model import task_model

DT = 0.0025   # the fast recipe's physics step [s]


def test_a_bad_integrator_is_refused_in_one_line():
    with pytest.raises(ValueError) as e:
        EnvConfig(integrator="rk4")
    assert str(e.value) == "EnvConfig.integrator 'rk4' is not an integrator; allowed: euler, implicitfast"
    assert EnvConfig().integrator == "euler" and EnvConfig(integrator="implicitfast").integrator == "implicitfast"


def test_train_env_override_sets_the_integrator():
    from warp_humanoid.cli.run_config import resolve_run_config
    from warp_humanoid.cli.train import parse_args

    args = parse_args(["--task", "sym6", "--device", "cpu", "--env", "integrator=implicitfast"])
    run = resolve_run_config(args, "cpu")
    assert run.env_cfg.integrator == "implicitfast" and run.env_cfg.to_dict()["integrator"] == "implicitfast"


def test_sweep_grid_key_env_integrator_trains_both():
    """``sweep --grid env.integrator=euler,implicitfast``: one run per integrator, each resolved by
    train's own code (``sweep.plan.check_run``) to that integrator; a bad value is one line."""
    from warp_humanoid.cli.run_config import resolve_run_config
    from warp_humanoid.cli.train import parse_args
    from warp_humanoid.sweep.plan import SweepPlan, check_run, expand, parse_grid

    runs = expand(SweepPlan(("sym6",), (0,), 1000, parse_grid(["env.integrator=euler,implicitfast"]), device="cpu"))
    got = []
    for run in runs:
        check_run(run)
        assert "--env" in run.train_argv("x")
        got.append(resolve_run_config(parse_args(run.train_argv("x")), "cpu").env_cfg.integrator)
    assert got == ["euler", "implicitfast"]
    bad = expand(SweepPlan(("sym6",), (0,), 1000, parse_grid(["env.integrator=rk4"]), device="cpu"))[0]
    with pytest.raises(ValueError, match="allowed: euler, implicitfast"):
        check_run(bad)


def test_kernel_pruning_keeps_the_implicitfast_kernels_only_for_implicitfast():
    """``envs/kernel_pruning.py`` reads the model's integrator: Euler prunes mujoco_warp's
    implicit free-body kernels, implicitfast keeps them (``implicit()`` launches them) and still
    prunes the full-implicit ``_map_m2d``."""
    from warp_humanoid.envs.kernel_pruning import unused_kernels

    keys = [f"mujoco_warp._src.forward:{k}" for k in ("_implicit_free_body", "_implicit_free_body_reset_m")]
    euler = set(unused_kernels(task_model("legs")))
    implicit = set(unused_kernels(task_model("legs", None, "implicitfast")))
    assert all(k in euler for k in keys) and not any(k in implicit for k in keys)
    assert "mujoco_warp._src.forward:_map_m2d" in implicit


def test_task_model_sets_the_integrator():
    for name, value in INTEGRATORS.items():
        m = task_model("legs", None, name)
        assert int(m.opt.integrator) == value and integrator_name(m) == name
    assert int(task_model("legs").opt.integrator) == int(mujoco.mjtIntegrator.mjINT_EULER)   # the MJCF's


@pytest.fixture(scope="module")
def implicit_env():
    from warp_humanoid import make_env

    env = make_env("sym6", 2, "cpu", integrator="implicitfast", **timestep_overrides(DT))
    yield env
    env.close()


def test_warp_env_steps_with_implicitfast_and_matches_c_mujoco(implicit_env):
    """The mujoco_warp model integrates with implicitfast; 4 control steps (40 substeps of 2.5 ms)
    of zero actions from the reset state stay finite and end within qpos 1e-4, qvel 5e-3 of C
    MuJoCo's implicitfast run (measured: 4e-6 and 3e-4; tests/deploy/test_sim2sim.py allows 1e-3
    and 5e-2 for one step of random actions), and farther from C MuJoCo's Euler run (1.2e-3,
    1.6e-2): the comparison sees the integrator."""
    from warp_humanoid.deploy import sim2sim as s2
    from warp_humanoid.deploy.export import deployment_metadata

    env = implicit_env
    assert int(env.sim.m.opt.integrator) == int(mujoco.mjtIntegrator.mjINT_IMPLICITFAST)
    assert integrator_name(env.sim.mjm) == "implicitfast" and env.sim.timestep == DT
    env.reset()
    sd = env.sim.d
    q0, v0, w0 = sd.qpos.numpy().copy(), sd.qvel.numpy().copy(), sd.qacc_warmstart.numpy().copy()
    a = torch.zeros(env.num_envs, env.num_actions)
    for _ in range(4):
        env.step(a)
    q1, v1 = sd.qpos.numpy(), sd.qvel.numpy()
    assert np.isfinite(q1).all() and np.isfinite(v1).all()
    meta = deployment_metadata("sym6", env.cfg.variant, env.control_dt, env.cfg.reward.period, env.cfg.clock)

    def c_errors(integrator: str, w: int) -> tuple[float, float]:
        m = task_model("legs", None, integrator)
        m.opt.timestep = DT
        d = mujoco.MjData(m)
        d.qpos[:], d.qvel[:], d.qacc_warmstart[:] = q0[w], v0[w], w0[w]
        d.ctrl[:] = s2.actions_to_targets(a[w].numpy(), meta)[1]
        for _ in range(4 * env.cfg.decimation):
            mujoco.mj_step(m, d)
        return float(np.abs(d.qpos - q1[w]).max()), float(np.abs(d.qvel - v1[w]).max())

    for w in range(env.num_envs):
        dq, dv = c_errors("implicitfast", w)
        assert dq < 1e-4 and dv < 5e-3, f"world {w}: |dqpos| {dq:.1e}, |dqvel| {dv:.1e}"
        dq_e, dv_e = c_errors("euler", w)
        print(f"world {w}: Warp vs C MuJoCo after 4 control steps at {DT} s: implicitfast |dqpos| {dq:.1e}, "
              f"|dqvel| {dv:.1e}; euler {dq_e:.1e}, {dv_e:.1e}")
        assert dq_e > 1e-4 and dv_e > 5e-3, f"world {w}: Euler as close as implicitfast ({dq_e:.1e}, {dv_e:.1e})"


def ankle_sign_flips(integrator: str, dt: float, duration_s: float = 1.0, amplitude: float = 0.1,
                     seed: int = 0) -> float:
    """C MuJoCo, legs model from the init keyframe, PD targets = keyframe + uniform(+-amplitude)
    rad drawn every 25 ms control period: the fraction of substeps in which an ankle motor's
    velocity changes sign (a servo ringing at the step rate flips it every substep)."""
    m = task_model("legs", None, integrator)
    m.opt.timestep = dt
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("init").id)
    ankles = [i for i in range(m.nu) if "ankle" in m.actuator(i).name]
    dof = m.jnt_dofadr[m.actuator_trnid[ankles, 0]]
    rng = np.random.default_rng(seed)
    qd = []
    for _ in range(int(round(duration_s / 0.025))):
        d.ctrl[:] = m.key("init").ctrl + amplitude * rng.uniform(-1.0, 1.0, m.nu)
        for _ in range(int(round(0.025 / dt))):
            mujoco.mj_step(m, d)
            qd.append(d.qvel[dof].copy())
    qd = np.array(qd)
    assert np.isfinite(qd).all()
    return float((qd[1:] * qd[:-1] < 0).mean())


def test_implicitfast_rings_the_ankles_less_than_euler_at_2_5_ms():
    euler, implicit = ankle_sign_flips("euler", DT), ankle_sign_flips("implicitfast", DT)
    reference = ankle_sign_flips("euler", 0.001)   # the evaluation step: no step-rate ringing
    print(f"ankle velocity sign flips per substep: euler {euler:.3f}, implicitfast {implicit:.3f} at {DT} s; "
          f"euler {reference:.3f} at 1 ms")
    assert implicit < 0.5 * euler
    assert implicit < 3.0 * reference < euler


def test_c_mujoco_evaluation_stays_on_euler_unless_told():
    """sim2sim.policy_model: the model's Euler by default (the judge), whatever the metadata says
    the policy trained with; ``integrator`` switches it."""
    from warp_humanoid.deploy.sim2sim import policy_model

    meta = {"variant": "legs", "physics_dt": 0.001, "training_integrator": "implicitfast"}
    assert integrator_name(policy_model(meta, DT)) == "euler"
    m = policy_model(meta, DT, integrator="implicitfast")
    assert integrator_name(m) == "implicitfast" and m.opt.timestep == DT


def test_limits_tasks_train_implicitly_only_above_the_model_step():
    """``IMPLICIT_DAMPING``: the ``*_limits`` tasks' fast recipe (2.5 ms) trains with implicitfast,
    their 1 ms recipes and the nominal tasks keep the model's Euler, and the resolved run config of
    ``train`` says so."""
    from warp_humanoid.cli.run_config import resolve_run_config
    from warp_humanoid.cli.train import parse_args
    from warp_humanoid.envs.registry import task_recipe

    for task in ("sym10_limits", "wbc10_limits", "wbc_varying_limits"):
        fast, paper = task_recipe(task, "fast"), task_recipe(task, "paper")
        assert fast.env.timestep == DT and fast.env.fields["integrator"] == "implicitfast"
        assert paper.env.timestep is None and "integrator" not in paper.env.fields
    assert "integrator" not in task_recipe("sym10", "fast").env.fields
    assert task_recipe("wbc_deploy", "fast").env.fields["integrator"] == "implicitfast"
    for preset, want in (("fast", "implicitfast"), ("paper", "euler")):
        run = resolve_run_config(parse_args(["--task", "sym10_limits", "--preset", preset, "--device", "cpu"]), "cpu")
        assert run.env_cfg.integrator == want, preset
    argv = ["--task", "sym10_limits", "--preset", "fast", "--device", "cpu", "--env", "integrator=euler"]
    run = resolve_run_config(parse_args(argv), "cpu")
    assert run.env_cfg.integrator == "euler"                                     # the command line still wins
