"""Warm starts between the model variants: a ``legs`` checkpoint (12 motors) widened to the ``wbc``
model (the same 12 leg motors plus left/right shoulder pitch), and a ``wbc`` checkpoint narrowed to
``legs`` (``wbc_to_legs_checkpoint``); and between two tasks of one variant whose observations
differ (``observation_transplant_checkpoint``: e.g. ``wbc_varying_robust``'s v_x-only ``sensor``
observation widened to ``wbc_deploy``'s 3-axis command, ``sensor_omni``).

Beyond the paper, which trains wbc from scratch (Sect. 5.4): the widened networks compute exactly
what the legs networks computed — the new inputs (arm angles, velocities, previous actions) enter
with zero weights and the arm action means start at 0 (Eq. 7: the middle of the shoulder range,
which is the init pose) — so training starts from a walking gait instead of from noise. Columns and
rows are matched by column name (``envs/observation_layout.py``: ``entry/motor`` for per-motor and
joint entries, ``entry[i]`` otherwise; each task's own observation and clock setting; the few renamed
quantities in ``COLUMN_ALIASES``) and motor name, never by index.

Train from the result with ``scripts/train.py --task <target task> --init-from OUT.pt`` (weights only:
the preset's fresh optimizer, iteration 0). The file also carries an empty (freshly initialised)
Adam state, so every loader that calls ``runner.load(path)`` (evaluate, play, ``--resume``) accepts it.
"""

from __future__ import annotations

import copy
from typing import NamedTuple

import torch

from warp_humanoid.envs.observation_layout import observation_layout
from warp_humanoid.robot.names import motor_names
from warp_humanoid.rl.warm_start import NORM_PREFIX, linear_keys

_NORM_FILL = {"_mean": 0.0, "_var": 1.0, "_std": 1.0}
"""Normaliser state of an input the legs policy never saw: mean 0, variance 1, i.e. the raw value
(radians, rad/s, normalised actions are all O(1)). It does not affect the initial outputs (the
column's weights are 0); RSL-RL then updates it with the legs' sample count, so it moves slowly."""


COLUMN_ALIASES: dict[str, str] = {"vx_cmd[0]": "command[0]"}
"""Source column -> target column holding the same quantity under another entry's name, applied only
where the target lacks the source's name. ``vx_cmd[0]`` (the v_x-only tasks' forward command, m/s) is
``command[0]`` (the 3-axis command's v_x, m/s, heading frame): a v_x-only task walks straight ahead
(heading frame x = world x) and commands neither v_y nor a yaw rate, i.e. the command (v_x, 0, 0),
as ``deploy/sim2sim`` builds it for a ``command`` policy given a v_x alone."""


class TaskInputs(NamedTuple):
    """What a transplant reads of a task: model variant, motors (action order) and the column names
    of its policy and critic observations (``envs/observation_layout.py``)."""

    variant: str
    motors: tuple[str, ...]
    policy: list[str]
    critic: list[str]


def _task_inputs(task: str, variant: str | None = None) -> TaskInputs:
    """The ``TaskInputs`` of ``task`` (its own observation and clock setting); ``variant``: the
    model variant it must be of (None: any)."""
    from warp_humanoid.envs.registry import make_task_config

    cfg = make_task_config(task)
    if variant is not None and cfg.variant != variant:
        raise ValueError(f"task {task!r} is of model variant {cfg.variant!r}, expected a {variant!r} task")
    motors = motor_names(cfg.variant)
    return TaskInputs(cfg.variant, motors, *observation_columns(motors, bool(cfg.clock), cfg.observation))


def observation_columns(motors: tuple[str, ...], clock: bool,
                        observation: str = "paper") -> tuple[list[str], list[str]]:
    """Column names of the (policy, critic) observations for a motor list, clock flag and named
    observation (``observation_layout.OBSERVATIONS``)."""
    layout = observation_layout(motors, clock, observation)
    return layout.policy_columns(), layout.critic_columns()


def aliased(old: list[str], new: list[str]) -> list[str]:
    """``old`` column names with ``COLUMN_ALIASES`` applied where ``new`` lacks the name; two old
    columns may not end up with one name (one of them would be dropped)."""
    have = set(new)
    out = [n if n in have else COLUMN_ALIASES.get(n, n) for n in old]
    clash = sorted({n for n in out if out.count(n) > 1})
    if clash:
        raise ValueError(f"the source observation would hold column(s) {', '.join(clash)} twice after "
                         f"renaming {', '.join(f'{a} -> {b}' for a, b in COLUMN_ALIASES.items())}")
    return out


def _input_maps(src: TaskInputs, dst: TaskInputs) -> tuple[list[int | None], list[int | None]]:
    """``column_map`` of the (policy, critic) inputs from ``src`` to ``dst``, aliases applied."""
    return (column_map(aliased(src.policy, dst.policy), dst.policy),
            column_map(aliased(src.critic, dst.critic), dst.critic))


def column_map(old: list[str], new: list[str]) -> list[int | None]:
    """For each new column the index of the same-named old column, or None if it is new. Every old
    column must survive: dropping one would change what the network computes."""
    index = {n: i for i, n in enumerate(old)}
    lost = sorted(set(old) - set(new))
    if lost:
        raise ValueError(f"the target observation lacks {len(lost)} column(s) of the source: {', '.join(lost)}")
    return [index.get(n) for n in new]


def _reindex(t: torch.Tensor, idx: list[int | None], fill, dim: int) -> torch.Tensor:
    """``t`` re-indexed along ``dim``: entry k is old entry ``idx[k]``, or ``fill`` where it is None."""
    known = torch.tensor([i is not None for i in idx])
    out = t.index_select(dim, torch.tensor([0 if i is None else i for i in idx])).clone()
    out.movedim(dim, 0)[~known] = fill
    return out


def _widen_inputs(sd: dict, cols: list[int | None]) -> dict:
    """State dict with the first layer and the normaliser buffers re-indexed to ``cols``; new
    columns get zero weights and the ``_NORM_FILL`` statistics (a copy: the source is untouched)."""
    sd = {k: v.clone() for k, v in sd.items()}
    first = linear_keys(sd)[0]
    sd[first] = _reindex(sd[first], cols, 0.0, dim=1)
    for name, fill in _NORM_FILL.items():
        key = NORM_PREFIX + name
        if key in sd:
            sd[key] = _reindex(sd[key], cols, fill, dim=-1)
    return sd


_STD_KEYS = ("distribution.std_param", "distribution.log_std_param")
"""RSL-RL GaussianDistribution's per-action noise parameter: the std itself, or its log."""


def _std_key(sd: dict) -> str:
    """Which of ``_STD_KEYS`` the actor state dict ``sd`` holds."""
    for key in _STD_KEYS:
        if key in sd:
            return key
    raise ValueError(f"actor has no Gaussian std parameter ({' or '.join(map(repr, _STD_KEYS))}): "
                     "not a GaussianDistribution actor")


def _widen_actions(sd: dict, rows: list[int | None]) -> dict:
    """Actor state dict with the last layer and the Gaussian std re-indexed to ``rows``: new
    rows (arm motors) get zero weights and bias, and the mean of the copied std values."""
    sd = dict(sd)
    last = linear_keys(sd)[-1]
    for key in (last, last[: -len("weight")] + "bias"):
        sd[key] = _reindex(sd[key], rows, 0.0, dim=0)
    key = _std_key(sd)
    std = sd[key]
    fill = std.mean() if key == _STD_KEYS[0] else std.exp().mean().log()
    sd[key] = _reindex(std, rows, fill, dim=0)
    return sd


def _fresh_optimizer_state(ckpt: dict, n_params: int) -> dict | None:
    """Adam state as a fresh optimizer has it (no moments; the source's hyperparameters, learning
    rate included): RSL-RL's full ``load`` requires the key, and the old moments no longer fit.
    None if the source has none or its parameter count differs."""
    opt = ckpt.get("optimizer_state_dict")
    if opt is None or sum(len(g["params"]) for g in opt["param_groups"]) != n_params:
        return None
    return {"state": {}, "param_groups": copy.deepcopy(opt["param_groups"])}


def _n_params(sd: dict) -> int:
    """Number of parameter tensors (normaliser entries are buffers)."""
    return sum(not k.startswith(NORM_PREFIX) for k in sd)


def _transplanted(src: dict, actor: dict, critic: dict, **tasks: str) -> dict:
    """The output checkpoint: iteration 0, ``infos`` naming the tasks and the source iteration,
    and a fresh Adam state where the source has one (see ``_fresh_optimizer_state``)."""
    out = {"actor_state_dict": actor, "critic_state_dict": critic, "iter": 0,
           "infos": {"transplant": {**tasks, "source_iter": src.get("iter")}}}
    opt = _fresh_optimizer_state(src, _n_params(actor) + _n_params(critic))
    if opt is not None:
        out["optimizer_state_dict"] = opt
    return out


def _check_dims(ckpt: dict, n_policy: int, n_critic: int, n_motors: int, task: str) -> None:
    from warp_humanoid.rl.checkpoint import checkpoint_dims

    if "critic_state_dict" not in ckpt or "actor_state_dict" not in ckpt:
        raise ValueError("not an RSL-RL PPO checkpoint (needs 'actor_state_dict' and 'critic_state_dict')")
    obs, act = checkpoint_dims(ckpt)
    critic_w = ckpt["critic_state_dict"][linear_keys(ckpt["critic_state_dict"])[0]]
    if (obs, act, critic_w.shape[1]) != (n_policy, n_motors, n_critic):
        raise ValueError(f"checkpoint has {obs} policy observations, {act} actions and {critic_w.shape[1]} critic "
                         f"observations, but task {task!r} has {n_policy}, {n_motors} and {n_critic}")


def legs_to_wbc_checkpoint(ckpt: dict, legs_task: str = "sym6", wbc_task: str = "wbc_varying") -> dict:
    """A ``wbc_task`` checkpoint whose actor and critic reproduce the ``legs_task`` checkpoint ``ckpt``.

    * first Linear layer of actor and critic: columns of the legs observations copied by name (per
      motor by motor name); new columns (arm quantities, or clock if only the target has it) zero.
    * actor last layer: leg-motor rows copied by motor name; arm rows zero weight and bias, so the
      arm action means are 0 (the middle of the shoulder range, Eq. 7).
    * Gaussian std of the arm motors: the mean of the legs' std values — the same exploration
      scale as the legs, rather than the preset's ``init_std`` that the legs have long left.
    * observation normaliser: leg entries copied by name, new entries mean 0 and variance/std 1;
      the sample count is kept (so the legs' statistics stay trusted).
    * critic last layer unchanged (scalar value).
    * iteration 0 and an empty Adam state (the old moments no longer fit; see
      ``_fresh_optimizer_state``); ``infos`` records the source.
    """
    legs, wbc = _task_inputs(legs_task, "legs"), _task_inputs(wbc_task, "wbc")
    _check_dims(ckpt, len(legs.policy), len(legs.critic), len(legs.motors), legs_task)
    pol, crit = _input_maps(legs, wbc)

    actor = _widen_inputs(ckpt["actor_state_dict"], pol)
    actor = _widen_actions(actor, column_map(list(legs.motors), list(wbc.motors)))
    critic = _widen_inputs(ckpt["critic_state_dict"], crit)
    return _transplanted(ckpt, actor, critic, legs_task=legs_task, wbc_task=wbc_task)


def _normaliser_eps() -> float:
    """The ``eps`` RSL-RL's observation normaliser adds to the std (not stored in checkpoints)."""
    import inspect

    from rsl_rl.modules.normalization import EmpiricalNormalization

    return float(inspect.signature(EmpiricalNormalization.__init__).parameters["eps"].default)


def _narrow_inputs(sd: dict, keep: list[int], drop: list[int], value: float = 0.0) -> dict:
    """State dict restricted to the input columns ``keep``. The dropped columns are inputs the
    target model holds at the raw ``value``; their first-layer contribution at that value,
    ``W[:, drop] @ normalise(value)``, is folded into the first bias, so the narrowed network
    computes what the wide one computed for those inputs held there (a copy)."""
    sd = {k: v.clone() for k, v in sd.items()}
    first = linear_keys(sd)[0]
    bias = first[: -len("weight")] + "bias"
    z = torch.full((len(drop),), value, dtype=sd[first].dtype)
    if NORM_PREFIX + "_mean" in sd:
        mean, std = sd[NORM_PREFIX + "_mean"][0, drop], sd[NORM_PREFIX + "_std"][0, drop]
        z = (z - mean) / (std + _normaliser_eps())
    sd[bias] = sd[bias] + sd[first][:, drop] @ z
    sd[first] = sd[first][:, keep]
    for name in _NORM_FILL:
        if NORM_PREFIX + name in sd:
            sd[NORM_PREFIX + name] = sd[NORM_PREFIX + name][..., keep]
    return sd


def _narrow_actions(sd: dict, rows: list[int]) -> dict:
    """Actor state dict keeping only the action ``rows`` (last layer, bias and Gaussian std)."""
    sd = dict(sd)
    last = linear_keys(sd)[-1]
    for key in (last, last[: -len("weight")] + "bias"):
        sd[key] = sd[key][rows].clone()
    key = _std_key(sd)
    sd[key] = sd[key][rows].clone()
    return sd


def _kept_and_dropped(old: list[str], new: list[str]) -> tuple[list[int], list[int]]:
    """(index in ``old`` of each ``new`` column, indices of the ``old`` columns ``new`` lacks).
    Every new column must exist in the old observation."""
    index = {n: i for i, n in enumerate(old)}
    missing = [n for n in new if n not in index]
    if missing:
        raise ValueError(f"the source observation lacks {len(missing)} column(s) of the target: {', '.join(missing)}")
    kept = set(new)
    return [index[n] for n in new], [i for i, n in enumerate(old) if n not in kept]


def wbc_to_legs_checkpoint(ckpt: dict, wbc_task: str = "wbc6", legs_task: str = "sym6") -> dict:
    """A ``legs_task`` checkpoint whose actor and critic compute what the ``wbc_task`` checkpoint
    ``ckpt`` computes with the arms held where the ``legs`` model fixes them: shoulder angle 0 (the
    init pose), shoulder velocity 0 and previous shoulder action 0 (Eq. 7: the middle of the range).

    * first Linear layer of actor and critic: the legs columns copied by name; the arm columns
      dropped, their contribution at those values folded into the first bias (``_narrow_inputs``);
    * actor last layer and Gaussian std: the leg-motor rows;
    * observation normaliser: the legs entries, sample count kept;
    * iteration 0 and an empty Adam state, as ``legs_to_wbc_checkpoint`` does.

    The legs robot cannot swing its arms, so the gait needs training on the legs task afterwards
    (``scripts/train.py --task <legs task> --init-from OUT.pt``); this only starts it from a gait.
    """
    wbc, legs = _task_inputs(wbc_task, "wbc"), _task_inputs(legs_task, "legs")
    _check_dims(ckpt, len(wbc.policy), len(wbc.critic), len(wbc.motors), wbc_task)

    pol, crit = _kept_and_dropped(wbc.policy, legs.policy), _kept_and_dropped(wbc.critic, legs.critic)
    arms = tuple(f"/{m}" for m in wbc.motors if m not in legs.motors)
    not_arm = [wbc.policy[i] for i in pol[1] if not wbc.policy[i].endswith(arms)]
    if not_arm:
        raise ValueError(f"narrowing {wbc_task!r} to {legs_task!r} would drop non-arm inputs ({', '.join(not_arm)}); "
                         "only the arm columns may be dropped: pick a legs task with the same observation and "
                         "clock setting")
    actor = _narrow_inputs(ckpt["actor_state_dict"], *pol)
    actor = _narrow_actions(actor, _kept_and_dropped(list(wbc.motors), list(legs.motors))[0])
    critic = _narrow_inputs(ckpt["critic_state_dict"], *crit)
    return _transplanted(ckpt, actor, critic, wbc_task=wbc_task, legs_task=legs_task)


def observation_transplant_maps(from_task: str, to_task: str) -> tuple[TaskInputs, list[int | None], list[int | None]]:
    """(source ``TaskInputs``, policy and critic ``column_map``) of an observation transplant from
    ``from_task`` to ``to_task``: one model variant, every source column kept. Needs no checkpoint,
    so a command line is checked before one is read."""
    src, dst = _task_inputs(from_task), _task_inputs(to_task)
    if src.variant != dst.variant:
        raise ValueError(f"task {from_task!r} is of model variant {src.variant!r} and {to_task!r} of {dst.variant!r}: "
                         "an observation transplant keeps the model (legs <-> wbc: legs_to_wbc_checkpoint, "
                         "wbc_to_legs_checkpoint, i.e. transplant --legs-task/--wbc-task)")
    try:
        return (src, *_input_maps(src, dst))
    except ValueError as e:
        raise ValueError(f"{from_task!r} -> {to_task!r}: {e}") from None


def observation_transplant_checkpoint(ckpt: dict, from_task: str, to_task: str) -> dict:
    """A ``to_task`` checkpoint whose actor and critic compute what the ``from_task`` checkpoint
    ``ckpt`` computes, for two tasks of one model variant whose observations differ (e.g.
    ``wbc_varying_robust`` -> ``wbc_deploy``: the v_x command becomes ``command[0]``, and v_y and
    the yaw rate are new inputs).

    * first Linear layer of actor and critic: columns copied by name (``COLUMN_ALIASES`` where the
      target lacks a source name); new columns zero, so they do not change the outputs; a source
      column the target lacks is refused (dropping it would change what the network computes);
    * observation normaliser: copied entries by name, new ones mean 0 and variance/std 1, sample
      count kept;
    * actor last layer, Gaussian std and critic last layer unchanged (the same motors);
    * iteration 0 and an empty Adam state, as ``legs_to_wbc_checkpoint`` does.
    """
    src, pol, crit = observation_transplant_maps(from_task, to_task)
    _check_dims(ckpt, len(src.policy), len(src.critic), len(src.motors), from_task)
    actor = _widen_inputs(ckpt["actor_state_dict"], pol)
    critic = _widen_inputs(ckpt["critic_state_dict"], crit)
    return _transplanted(ckpt, actor, critic, from_task=from_task, to_task=to_task)


__all__ = ["COLUMN_ALIASES", "TaskInputs", "legs_to_wbc_checkpoint", "wbc_to_legs_checkpoint",
           "observation_transplant_checkpoint", "observation_transplant_maps",
           "observation_columns", "column_map", "aliased"]
