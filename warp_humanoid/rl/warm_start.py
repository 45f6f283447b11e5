"""Warm start of a new run from another task's checkpoint (``scripts/train.py --init-from``):
inputs that the source task held constant.

A task with one commanded speed (``sym6``, ``wbc6``, ``sym10``) feeds the policy the same v_cmd in
every sample. RSL-RL's observation normaliser then learns a standard deviation of about 0 for that
column, so its normalised value (x - mean) / (std + 0.01) was 0 in every sample and the column's
first-layer weights never mattered. A target task that varies the input (``wbc_varying``: -4 to
10 km/h) would feed the warm-started network (x - mean) / 0.01, i.e. values of
+-100 where it only ever saw 0, and the normaliser, which keeps the source's sample count, takes
millions of samples to widen again (measured: a ``wbc_varying`` run warm-started from ``wbc6``
still had std 0.34 m/s for v_cmd after 0.73 M steps, against about 1.2 m/s in its schedules).

:func:`neutralise_constant_inputs` gives each such column the raw scale (variance 1: the inputs
are O(1) in SI units) and zero first-layer weights, in actor and critic. The networks compute
exactly what they did on the source task (the column's contribution was 0 and stays 0 at the
source's value), and training learns the column's weights from inputs of sane size.
"""

from __future__ import annotations

import copy
import re

import torch

CONSTANT_STD = 1e-3
"""A normaliser column with std below this [in the input's units] saw a constant input; 1e-3 is
far below every varying input of the observation (Table 1) and far above float32 round-off of a
constant (about 1e-7 of its value)."""

NORM_PREFIX = "obs_normalizer."
"""State-dict prefix of an RSL-RL MLPModel's observation normaliser buffers."""
_LINEAR = re.compile(r"^mlp\.(\d+)\.weight$")


def linear_keys(state_dict: dict) -> list[str]:
    """``mlp.<k>.weight`` keys of an RSL-RL MLPModel state dict, in layer order."""
    keys = [k for k in state_dict if _LINEAR.match(k)]
    return sorted(keys, key=lambda k: int(_LINEAR.match(k).group(1)))


def constant_columns(state_dict: dict, min_std: float = CONSTANT_STD) -> list[int]:
    """Indices of the normaliser columns of an actor or critic state dict whose std < ``min_std``;
    empty if the network has no normaliser (``obs_normalization`` off)."""
    std = state_dict.get(NORM_PREFIX + "_std")
    if std is None:
        return []
    return torch.nonzero(std.reshape(-1) < min_std).flatten().tolist()


def neutralise_constant_inputs(ckpt: dict, min_std: float = CONSTANT_STD) -> tuple[dict, dict[str, list[int]]]:
    """A copy of RSL-RL checkpoint ``ckpt`` in which every observation column that its normaliser
    saw as constant (std < ``min_std``) has variance/std 1 and zero first-layer weights, in the
    actor and the critic; the mean (the constant value) and the sample count stay.

    Returns (checkpoint, {"actor": [columns], "critic": [columns]}). Networks without a
    normaliser are returned unchanged (their raw constant input had full weight: nothing to fix)."""
    if not min_std > 0.0:
        raise ValueError(f"min_std must be > 0, got {min_std!r}")
    out = copy.copy(ckpt)
    changed: dict[str, list[int]] = {}
    for role in ("actor", "critic"):
        key = f"{role}_state_dict"
        if key not in ckpt:
            raise ValueError(f"not an RSL-RL PPO checkpoint: no {key!r}")
        sd = {k: v.clone() for k, v in ckpt[key].items()}
        cols = constant_columns(sd, min_std)
        if cols:
            idx = torch.tensor(cols)
            sd[NORM_PREFIX + "_var"][..., idx] = 1.0
            sd[NORM_PREFIX + "_std"][..., idx] = 1.0
            layers = linear_keys(sd)
            if not layers:
                raise ValueError(f"{key} has no 'mlp.<k>.weight' layer: not an RSL-RL MLPModel")
            sd[layers[0]][:, idx] = 0.0
        out[key] = sd
        changed[role] = cols
    return out, changed


def neutralised_column_names(changed: dict[str, list[int]], policy_columns: list[str],
                             critic_columns: list[str]) -> dict[str, list[str]]:
    """The names of the columns :func:`neutralise_constant_inputs` changed, in the target task's
    observation layout (its own: a sensor-only critic has columns the paper layout lacks)."""
    cols = {"actor": policy_columns, "critic": critic_columns}
    for role, idx in changed.items():
        bad = [i for i in idx if not 0 <= i < len(cols[role])]
        if bad:
            raise ValueError(f"the checkpoint's {role} input column(s) {bad} lie outside the task's "
                             f"{len(cols[role])}-column observation")
    return {role: [cols[role][i] for i in idx] for role, idx in changed.items()}


__all__ = ["CONSTANT_STD", "NORM_PREFIX", "constant_columns", "linear_keys", "neutralise_constant_inputs",
           "neutralised_column_names"]
