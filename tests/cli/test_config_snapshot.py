"""The run configuration (``config.json``) of every task x preset equals the committed snapshot
``data/config_snapshot.json`` (written by the code before the agent presets lost their environment
settings), up to the documented changes in ``expected``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import tasks

from warp_humanoid.cli.run_config import resolve_run_config
from warp_humanoid.cli.train import parse_args
from warp_humanoid.rl.presets import PRESETS
from warp_humanoid.rl.symmetry import AUGMENT_FUNC

TASKS = tuple(s.name for s in tasks.SCENARIOS)  # the task table (other tests may register more)
SNAPSHOT = json.loads((Path(__file__).parent / "data" / "config_snapshot.json").read_text())


def expected(task: str, preset: str) -> dict:
    """The snapshot entry with the documented changes: the agent preset no longer carries ``reward``
    and ``physics_dt`` (the fast recipe's EnvOverrides put the same values into ``env_cfg``, which is
    unchanged), the symmetry function moved to ``warp_humanoid.rl.symmetry:augment``, and the fields
    added since (steering, motor-limit terms) appear at their defaults, which leave the paper's tasks
    as they were."""
    entry = json.loads(json.dumps(SNAPSHOT[f"{task}/{preset}"]))
    entry["preset"].pop("reward")
    entry["preset"].pop("physics_dt")
    symmetry = entry["train_cfg"]["algorithm"].get("symmetry_cfg")
    if symmetry is not None:
        assert symmetry["data_augmentation_func"] == "warp_humanoid.symmetry:augment"
        symmetry["data_augmentation_func"] = AUGMENT_FUNC
    # the steering fields, at their defaults (the paper's observation, geometry and schedules)
    entry["env_cfg"].update({"observation": "paper", "geometry": "paper", "commands": None})
    entry["env_cfg"]["prune_kernels"] = True  # compile only the kernels the model launches (envs/kernel_pruning.py)
    entry["env_cfg"]["integrator"] = "euler"  # the model's own integrator (envs/integrator.py)
    entry["env_cfg"]["broadphase"] = "nxn"  # mujoco_warp's all-pairs broad phase (envs/broadphase.py)
    entry["env_cfg"]["solver_iterations"] = None  # the model's solver iteration limit
    entry["env_cfg"]["reward"].update({"w_vy_tracking": 0.0, "w_yaw_rate_tracking": 0.0, "symmetry_max_vy": 0.1,
                                       "symmetry_max_yaw_rate": 0.1})
    # the motor-limit terms, off (weight 0) in every task of the snapshot
    entry["env_cfg"]["reward"].update({"w_torque_limit": 0.0, "w_stance_liftoff": 0.0, "w_orientation_speed": 0.0,
                                       "torque_limit_fraction": 0.9, "liftoff_min_stance_weight": 1.0})
    return entry


def test_the_snapshot_covers_every_task_and_preset():
    assert set(SNAPSHOT) == {f"{t}/{p}" for t in TASKS for p in PRESETS}


@pytest.mark.parametrize("preset", PRESETS)
def test_resolved_run_config_equals_the_snapshot(preset):
    for task in TASKS:
        run = resolve_run_config(parse_args(["--task", task, "--preset", preset, "--device", "cpu"]), "cpu")
        written = json.loads(json.dumps(run.to_dict(), default=str))  # as train.py writes config.json
        got = {key: written[key] for key in ("preset", "train_cfg", "env_cfg")}
        assert got == expected(task, preset), f"{task}/{preset}"


def test_fast_recipe_differs_from_paper_only_where_its_env_overrides_say():
    def env_cfg(preset):
        args = parse_args(["--task", "sym6", "--preset", preset, "--device", "cpu", "--num-envs", "32"])
        return json.loads(json.dumps(resolve_run_config(args, "cpu").env_cfg.to_dict()))

    paper, fast = env_cfg("paper"), env_cfg("fast")
    diff = {k for k in paper if paper[k] != fast[k]}
    assert diff == {"timestep", "decimation", "reward"}
    assert {k for k in paper["reward"] if paper["reward"][k] != fast["reward"][k]} == {"w_orientation", "w_leg_overlap"}
