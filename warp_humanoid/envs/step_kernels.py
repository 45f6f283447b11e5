"""Warp kernels of the control step around the observation: action scaling (Eq. 7), episode
counters and non-finite detection, per-foot contact normal forces, reward guard, the reward terms
that the environment applies (``terms.STEP_TERM_NAMES``) and episode statistics. One thread per
world (or per contact / per world-and-motor)."""

from __future__ import annotations

import warp as wp

from warp_humanoid.envs.rewards.config import RewardConfig
from warp_humanoid.envs.rewards.terms import STEP_TERM_NAMES

wp.set_module_options({"enable_backward": False})  # never differentiated: no adjoint code, half the compile time


@wp.kernel
def apply_actions_kernel(actions_in: wp.array2d(dtype=float), ctrl_lo: wp.array(dtype=float),
                         ctrl_hi: wp.array(dtype=float), act: wp.array2d(dtype=float),
                         act1: wp.array2d(dtype=float), act2: wp.array2d(dtype=float),
                         ctrl: wp.array2d(dtype=float), nonfinite_actions: wp.array(dtype=wp.int32)):
    """Shift the action history (a_{t-2} <- a_{t-1} <- a_t), clip a_t to [-1, 1] and write the
    PD target of Eq. (7), theta_d = (hi - lo)/2 a + (hi + lo)/2, into ctrl. A non-finite action
    (a broken policy) is replaced by 0 and counted."""
    w, i = wp.tid()
    a = actions_in[w, i]
    if not wp.isfinite(a):
        a = 0.0
        wp.atomic_add(nonfinite_actions, 0, 1)
    a = wp.clamp(a, -1.0, 1.0)
    act2[w, i] = act1[w, i]
    act1[w, i] = act[w, i]
    act[w, i] = a
    lo = ctrl_lo[i]
    hi = ctrl_hi[i]
    ctrl[w, i] = 0.5 * (hi - lo) * a + 0.5 * (hi + lo)


@wp.kernel
def advance_kernel(qpos: wp.array2d(dtype=float), qvel: wp.array2d(dtype=float), ep_steps: wp.array(dtype=wp.int32),
                   ep_len_buf: wp.array(dtype=wp.int32), nonfinite: wp.array(dtype=wp.int32)):
    """After the physics substeps: count the control step and flag worlds whose state is NaN/Inf."""
    w = wp.tid()
    bad = int(0)
    for i in range(qpos.shape[1]):
        if not wp.isfinite(qpos[w, i]):
            bad = 1
    for i in range(qvel.shape[1]):
        if not wp.isfinite(qvel[w, i]):
            bad = 1
    nonfinite[w] = bad
    ep_steps[w] = ep_steps[w] + 1
    ep_len_buf[w] = ep_len_buf[w] + 1


@wp.kernel
def zero_foot_force_kernel(mask: wp.array(dtype=wp.bool), foot_fn: wp.array2d(dtype=float)):
    w = wp.tid()
    if mask[w]:
        foot_fn[w, 0] = 0.0
        foot_fn[w, 1] = 0.0


@wp.kernel
def accumulate_foot_force_kernel(mask: wp.array(dtype=wp.bool), nacon: wp.array(dtype=int), naconmax: int,
                                 contact_worldid: wp.array(dtype=int), contact_geom: wp.array(dtype=wp.vec2i),
                                 contact_force: wp.array(dtype=wp.spatial_vector),
                                 geom_foot: wp.array(dtype=wp.int32), foot_fn: wp.array2d(dtype=float)):
    """foot_fn[w, side] += normal force of every contact of a sole sphere of that foot (the
    contact-frame x component of mj_contactForce, i.e. the summed pyramid normal force) [N]."""
    c = wp.tid()
    if c >= wp.min(nacon[0], naconmax):
        return
    w = contact_worldid[c]
    if w < 0 or not mask[w]:
        return
    g = contact_geom[c]
    side = geom_foot[g[0]]
    if side < 0:
        side = geom_foot[g[1]]
    if side >= 0:
        wp.atomic_add(foot_fn, w, side, wp.spatial_top(contact_force[c])[0])


NUM_STEP_TERMS = wp.constant(len(STEP_TERM_NAMES))
"""Number of reward terms applied by the environment step (``terms.STEP_TERM_NAMES``)."""
step_term_vec = wp.types.vector(length=len(STEP_TERM_NAMES), dtype=wp.float32)
"""One float32 per environment-step reward term, in STEP_TERM_NAMES order."""

for _k, _name in enumerate(STEP_TERM_NAMES):  # STEP_SLOT_TERMINATION = 0, STEP_SLOT_LEG_OVERLAP = 1: row of step_terms
    globals()[f"STEP_SLOT_{_name.upper()}"] = wp.constant(_k)


def step_term_weights(cfg: RewardConfig) -> step_term_vec:
    """The weights w_k of the environment-step reward terms, STEP_TERM_NAMES order."""
    return step_term_vec(*cfg.weights(STEP_TERM_NAMES))


@wp.kernel
def episode_stats_kernel(nonfinite: wp.array(dtype=wp.int32), done: wp.array(dtype=wp.int32),
                         time_out: wp.array(dtype=wp.int32), overlap: wp.array(dtype=wp.int32),
                         step_weights: step_term_vec, ep_steps: wp.array(dtype=wp.int32),
                         terms: wp.array2d(dtype=float), total: wp.array(dtype=float), ep_sum: wp.array2d(dtype=float),
                         last_ep: wp.array2d(dtype=float), has_last: wp.array(dtype=float),
                         step_terms: wp.array2d(dtype=float)):
    """Zero the reward of non-finite worlds (no NaN reaches the learner), add the environment-step
    reward terms (``step_terms[k, w]`` = w_k r_k, r_k = 1 on the steps the term applies: a failed
    episode for termination, a leg-box overlap for leg_overlap), accumulate the weighted Table 2
    terms of the episode and, for ended worlds, store the per-step mean of each term."""
    w = wp.tid()
    K = terms.shape[1]
    ok = nonfinite[w] == 0 and wp.isfinite(total[w])
    r = step_term_vec()  # unweighted r_k in {0, 1}
    if ok:
        if done[w] != 0 and time_out[w] == 0:
            r[STEP_SLOT_TERMINATION] = 1.0
        if overlap[w] != 0:
            r[STEP_SLOT_LEG_OVERLAP] = 1.0
    else:
        total[w] = 0.0
    for k in range(NUM_STEP_TERMS):
        v = float(0.0)
        if r[k] != 0.0:  # a term that does not apply leaves the total untouched
            v = step_weights[k] * r[k]
            total[w] = total[w] + v
        step_terms[k, w] = v
    for k in range(K):
        if ok:
            ep_sum[w, k] = ep_sum[w, k] + terms[w, k]
        else:
            terms[w, k] = 0.0
    if done[w] != 0:
        n = float(wp.max(ep_steps[w], 1))
        for k in range(K):
            last_ep[w, k] = ep_sum[w, k] / n
        has_last[w] = 1.0
