"""envs/kernel_pruning.py: the rules match the installed mujoco_warp, our model prunes the expected
kernels, a model with the feature keeps them (no compiling), and on a hand-made two-kernel Warp
module in an empty kernel cache a removed kernel is put back (and its module recompiled, with
the unpruned hash) when a later model needs it."""

from __future__ import annotations

import mujoco
import pytest
import warp as wp

from kernel_pair import kernel_pair
from warp_humanoid.envs import kernel_pruning as kp
from warp_humanoid.envs.config import EnvConfig
from warp_humanoid.robot.mjcf import load_model

# the kernels our model never launches, per mujoco_warp module (compile profile of a cold start)
EXPECTED = {
    "smooth": {"_cfrc_ext", "_count_equality_constraints", "_flex_edges", "_flex_face_kinematics", "_flex_nodes",
               "_flex_rod_ref", "_flex_vertices", "_spatial_tendon_wrap", "_subtree_momentum",
               "_subtree_momentum_world", "_subtree_vel_forward", "_tendon_dot", "_transmission_body_moment_scale"},
    "forward": {"_implicit_free_body", "_implicit_free_body_reset_m", "_map_m2d", "_next_plastic_flex_bend",
                "_next_plastic_flex_interp", "_next_plastic_flex_stretch", "_next_plastic_joint",
                "_next_plastic_tendon", "_next_rod_twist", "_rk_accumulate_activation_velocity",
                "_rk_accumulate_velocity_acceleration", "_rk_correct_velocity", "_tendon_actuator_force_clamp",
                "_tendon_velocity"},
    "solver": {"_add_qfrc_smooth_eff", "_add_rod_twist_metric_dense", "_gather_J_dense", "_gather_J_sparse",
               "_gather_M_sparse", "_gather_dof_vecs_compact", "_gather_rhs_compact", "_init_compact_inertia",
               "_mul_m_sparse_compact", "_noslip_state", "_scatter_dof_vecs", "_scatter_solution"},
    "passive": {"_eff_contact_build", "_eval_rod_chains", "_flex_hessian_clear", "_fluid_force"},
}
TENDON_XML = """<mujoco><worldbody><body><joint name="a" type="hinge"/><geom size=".1"/>
<body><joint name="b" type="hinge"/><geom size=".1"/></body></body></worldbody>
<tendon><fixed name="t"><joint joint="a" coef="1"/><joint joint="b" coef="-1"/></fixed></tendon>
<actuator><motor tendon="t"/></actuator></mujoco>"""


def test_every_rule_names_a_kernel_of_the_installed_mujoco_warp():
    matched = kp.matched_rules()
    print(f"{len(matched)} of {len(kp.RULES)} kernel rules match the installed mujoco_warp")
    assert len(matched) == len(kp.RULES)
    assert len({(r.module, r.key) for r in kp.RULES}) == len(kp.RULES)   # one rule per kernel
    assert all(r.why for r in kp.RULES)


def test_our_model_prunes_the_kernels_it_never_launches():
    got = kp.unused_kernels(load_model(EnvConfig().variant))
    assert set(got) == {f"mujoco_warp._src.{m}:{k}" for m, keys in EXPECTED.items() for k in keys}


def test_a_model_with_the_feature_keeps_its_kernels():
    tendon = mujoco.MjModel.from_xml_string(TENDON_XML)
    unused = set(kp.unused_kernels(tendon))
    for key in ("_tendon_dot", "_spatial_tendon_wrap"):
        assert f"mujoco_warp._src.smooth:{key}" not in unused
    for key in ("_tendon_velocity", "_tendon_actuator_force_clamp"):
        assert f"mujoco_warp._src.forward:{key}" not in unused
    tendon.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    tendon.opt.density = 1.2
    tendon.opt.noslip_iterations = 2
    tendon.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    unused = set(kp.unused_kernels(tendon))
    for name in ("forward:_rk_correct_velocity", "passive:_fluid_force", "solver:_noslip_state",
                 "solver:_gather_M_sparse", "solver:_mul_m_sparse_compact"):
        assert f"mujoco_warp._src.{name}" not in unused
    assert "mujoco_warp._src.forward:_map_m2d" in unused   # implicit only
    tendon.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICIT
    assert "mujoco_warp._src.forward:_map_m2d" not in set(kp.unused_kernels(tendon))


PAIR = kernel_pair("kernel_pruning_pair")
MODULE, always, tendon_only = PAIR.module, PAIR.add_one, PAIR.scale_two   # the second: "tendons only"
TENDON_ONLY = tendon_only.key


@pytest.fixture
def pair_rules(tmp_path, monkeypatch):
    """One rule (``tendon_only`` unused without tendons) on the pair module, fresh pruning state,
    an empty kernel cache; the module is unloaded before and after."""
    rule = kp.KernelRule(MODULE.name, TENDON_ONLY, lambda mjm: mjm.ntendon == 0, "test: tendons only")
    monkeypatch.setattr(kp, "RULES", (rule,))
    monkeypatch.setattr(kp, "_removed", {})
    monkeypatch.setattr(kp, "_needed", set())
    with PAIR.in_empty_cache(str(tmp_path / "cache")):
        yield


def test_a_removed_kernel_comes_back_when_a_later_model_needs_it(pair_rules):
    full_hash = MODULE.get_module_hash()
    plain = load_model(EnvConfig().variant)
    tendon = mujoco.MjModel.from_xml_string(TENDON_XML)
    assert kp.prune_unused_kernels(plain) == [f"{MODULE.name}:{TENDON_ONLY}"]
    assert TENDON_ONLY not in MODULE.kernels and MODULE.get_module_hash() != full_hash
    a = wp.ones(4, dtype=wp.float32, device="cpu")
    wp.launch(always, dim=4, inputs=[a], device="cpu")
    wp.launch(tendon_only, dim=0, inputs=[a], device="cpu")   # zero-size: never touches the module
    with pytest.raises(Exception):
        wp.launch(tendon_only, dim=4, inputs=[a], device="cpu")   # a wrong rule fails loudly
    assert a.numpy().tolist() == [2.0] * 4

    assert kp.prune_unused_kernels(tendon) == []
    assert TENDON_ONLY in MODULE.kernels and MODULE.get_module_hash() == full_hash
    wp.launch(tendon_only, dim=4, inputs=[a], device="cpu")   # the module recompiled with it
    assert a.numpy().tolist() == [4.0] * 4
    assert kp.prune_unused_kernels(plain) == []   # once needed, kept: no recompile back and forth


def test_keep_all_kernels_puts_every_removed_kernel_back(pair_rules):
    full_hash = MODULE.get_module_hash()
    kp.select_kernels(load_model(EnvConfig().variant), prune=True)
    assert kp.select_kernels(load_model(EnvConfig().variant), prune=False) == []
    assert TENDON_ONLY in MODULE.kernels and MODULE.get_module_hash() == full_hash
