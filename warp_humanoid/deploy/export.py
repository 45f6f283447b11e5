"""Export a trained actor to ONNX (dynamic batch, observation normaliser included, deployment
metadata) and TorchScript, and read the metadata back.

The metadata is what a robot controller needs besides the network (see
``scripts/deploy_example.py``): observation layout with each entry's unit and frame (the network
takes the raw observation: RSL-RL's observation normaliser is part of the exported graph), action
scaling of Eq. (7), motor names and limits, PD gains of Eq. (8), control period, clock period, the
command ranges, the heading mode's gain and yaw-rate clamp, and the randomization (sensor noise,
latency, model ranges) the policy was trained with. The robot quantities are read from the
compiled MJCF, the observation layout, units and frames from ``envs/observation_layout.py`` and the
command ranges, heading law and randomization from the task's EnvConfig (each the single source
of truth), never typed here. torch is imported only by the export functions,
so the C MuJoCo side (``sim2sim``, the deployment example) can share ``META_KEY`` without it.
"""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np

from warp_humanoid.envs.commands import CommandConfig
from warp_humanoid.envs.height_scan import scan_offsets
from warp_humanoid.envs.observation_layout import ObservationLayout, observation_layout
from warp_humanoid.envs.randomization import RandomizationConfig
from warp_humanoid.envs.terrain import TerrainConfig
from warp_humanoid.robot.mjcf import load_model
from warp_humanoid.robot.names import motor_names

META_KEY = "warp_humanoid"
OBS_NORMALIZER_EMBEDDED = "embedded"
"""The metadata's ``obs_normalizer``: the network normalises its input itself (RSL-RL's running
mean / std, exported with the actor by :func:`export_onnx`), so a controller feeds the raw
observation, each entry in the unit and frame of ``obs_units``."""


def observation_units(layout: ObservationLayout) -> list[list[str]]:
    """The metadata's ``obs_units``: [name, unit, frame] of each policy entry of ``layout``, in
    the order of its ``obs_layout`` (``ObsEntry.unit`` / ``.frame``, ``envs/observation_layout.py``)."""
    return [[b.name, b.entry.unit, b.entry.frame] for b in layout.policy]


def heading_law(commands: CommandConfig | None) -> dict:
    """The metadata's heading-mode keys of the command generator ``commands``: ``heading_gain``
    [1/s] and ``heading_max_yaw_rate`` [rad/s], the yaw-rate command for a target heading being
    clip(heading_gain * wrap(target - psi), -heading_max_yaw_rate, heading_max_yaw_rate)
    (``commands.heading_yaw_rate``; psi = atan2(-R01, R11) the heading about world z,
    counter-clockwise positive, of the pelvis body-to-world rotation R = Rz(psi) Rx Ry,
    ``sim2sim.heading_tilt``; wrap to [-pi, pi)); both None for a task without a generator
    (command schedules)."""
    if commands is None:
        return {"heading_gain": None, "heading_max_yaw_rate": None}
    return {"heading_gain": float(commands.heading_gain), "heading_max_yaw_rate": float(commands.max_yaw_rate)}


def deployment_metadata(task: str, variant: str, control_dt: float, clock_period: float, clock: bool,
                        observation: str = "paper", training_physics_dt: float | None = None,
                        command_ranges: dict | None = None, randomization: RandomizationConfig | None = None,
                        training_integrator: str | None = None, commands: CommandConfig | None = None,
                        terrain: TerrainConfig | None = None) -> dict:
    """Everything besides the weights that a controller needs to run the policy of ``task``
    (model ``variant``, control period [s], gait clock period T [s], clock observed or not).
    ``obs_layout`` lists the policy entries of the observation layout as [name, start, stop]:
    exactly what a deployment builds (``sim2sim.policy_inputs``: the measurements they read);
    ``obs_units`` gives [name, unit, frame] of the same entries (:func:`observation_units`) and
    ``obs_normalizer`` = ``"embedded"`` says the network takes them raw (:data:`OBS_NORMALIZER_EMBEDDED`);
    ``observation`` names the selection (``observation_layout.OBSERVATIONS``).
    ``physics_dt`` is the model's step (1 ms), the default step of a simulated evaluation;
    ``training_physics_dt`` the step the policy was trained at [s] (None: unknown). They may differ
    (the ``fast`` recipe trains at 2.5 ms), and a policy can depend on its training step, so an
    evaluation names the step it ran at (``evaluate --physics-dt``). ``training_integrator`` is
    the integrator it was trained with (``envs/integrator.py``; None: unknown); a simulated
    evaluation steps the model's Euler unless told otherwise (``evaluate --integrator``).
    ``command_ranges``: (low, high) per command axis the policy was trained on
    (``EnvConfig.command_ranges``: v_x, v_y [m/s] heading frame, yaw rate [rad/s] about world z,
    counter-clockwise positive); ``heading_gain`` [1/s], ``heading_max_yaw_rate`` [rad/s]: the
    heading law of the task's command generator ``commands`` (:func:`heading_law`; None without
    one); ``randomization``: what it was trained to tolerate (sensor noise
    half-widths ``obs_noise`` per observation entry, actuation ``latency_s`` range, encoder offsets,
    model and gain ranges; ``envs/randomization.py``); None where unknown or absent.
    ``height_scan_offsets``: the heading-frame (dx, dy) [m] of each height-scan column from its
    foot's sole centre (``envs/height_scan.py``), None without a height scan.
    ``training_terrain``: the ground the policy was trained on, ``TerrainConfig.to_dict`` of
    ``terrain`` (``TerrainConfig.of`` reads it back), None for the paper's flat plane; a file
    exported before the key was recorded lacks it (unknown)."""
    m = load_model(variant)
    names = motor_names(variant)
    layout = observation_layout(names, clock, observation)
    ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in names]
    lo, hi = m.actuator_ctrlrange[ids, 0], m.actuator_ctrlrange[ids, 1]
    return {
        "task": task, "variant": variant, "motor_names": list(names),
        "motor_lower": lo.tolist(), "motor_upper": hi.tolist(),
        "action_scale": ((hi - lo) / 2).tolist(), "action_offset": ((hi + lo) / 2).tolist(),
        "action_clip": 1.0,
        "kp": m.actuator_gainprm[ids, 0].tolist(), "kd": (-m.actuator_biasprm[ids, 2]).tolist(),
        "torque_limit": m.actuator_forcerange[ids, 1].tolist(),
        "init_pelvis_z": float(m.key("init").qpos[2]),  # the reference of the Δz observation [m]
        "control_dt": control_dt, "physics_dt": float(m.opt.timestep),
        "training_physics_dt": None if training_physics_dt is None else float(training_physics_dt),
        "training_integrator": training_integrator,
        "clock_period": clock_period, "clock": clock,
        "observation": observation, "obs_layout": layout.metadata(), "num_obs": layout.num_policy,
        "obs_units": observation_units(layout), "obs_normalizer": OBS_NORMALIZER_EMBEDDED,
        "num_actions": len(names),
        "height_scan_offsets": scan_offsets().tolist() if "height_scan" in layout.policy_slices() else None,
        "command_ranges": None if command_ranges is None else {k: [float(lo), float(hi)]
                                                               for k, (lo, hi) in command_ranges.items()},
        **heading_law(commands),
        "randomization": None if randomization is None else randomization.to_dict(),
        "training_terrain": None if terrain is None else terrain.to_dict(),
        "notes": "input: the raw observation in obs_layout order, units and frames of obs_units (SI); the "
                 "observation normaliser is inside the network; "
                 "target = action_offset + action_scale * clip(a, -1, 1) (Eq. 7); "
                 "tau = kp (target - q) - kd qdot, limited to +-torque_limit (Eq. 8); "
                 "command: vx, vy [m/s] in the heading frame, yaw_rate [rad/s] about world z, counter-clockwise "
                 "positive; heading mode: yaw_rate = clip(heading_gain * wrap(target - psi), "
                 "+-heading_max_yaw_rate), psi = atan2(-R[0][1], R[1][1]) of the pelvis body-to-world rotation R "
                 "(the heading about world z), wrap to [-pi, pi); obs_noise: uniform half-widths in the entry's unit; "
                 "latency_s: actuation delay [s]",
    }


def _onnx_module(policy: torch.nn.Module) -> torch.nn.Module:
    """RSL-RL's ONNX wrapper: rsl-rl-lib 5.5.1 requires ``as_onnx(verbose)``, 5.5.2 takes no argument."""
    import inspect

    if "verbose" in inspect.signature(policy.as_onnx).parameters:
        return policy.as_onnx(verbose=False)
    return policy.as_onnx()


def export_onnx(policy: torch.nn.Module, path: str | Path, metadata: dict) -> Path:
    """Write the actor (with RSL-RL's observation normaliser) as ONNX with a dynamic batch axis.
    ValueError if ``metadata`` says the normaliser is embedded (``obs_normalizer``) and the
    exported module has none."""
    import onnx
    import torch

    path = Path(path)
    model = _onnx_module(policy).to("cpu").eval()
    if metadata.get("obs_normalizer") == OBS_NORMALIZER_EMBEDDED and not hasattr(model, "obs_normalizer"):
        raise ValueError(f"the metadata says the observation normaliser is embedded, but the ONNX module "
                         f"{type(model).__name__} has no obs_normalizer")
    path.parent.mkdir(parents=True, exist_ok=True)
    dummy = model.get_dummy_inputs()
    torch.onnx.export(model, dummy, str(path), export_params=True, opset_version=18, dynamo=False,
                      input_names=model.input_names, output_names=model.output_names,
                      dynamic_axes={n: {0: "batch"} for n in model.input_names + model.output_names})
    proto = onnx.load(str(path))
    entry = proto.metadata_props.add()
    entry.key, entry.value = META_KEY, json.dumps(metadata)
    onnx.save(proto, str(path))
    return path


def export_torchscript(policy: torch.nn.Module, path: str | Path) -> Path:
    import torch

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.jit.script(policy.as_jit().to("cpu").eval()).save(str(path))
    return path


def read_onnx_metadata(path: str | Path) -> dict:
    import onnx

    proto = onnx.load(str(path), load_external_data=False)
    for p in proto.metadata_props:
        if p.key == META_KEY:
            return json.loads(p.value)
    raise ValueError(f"{path} has no {META_KEY!r} metadata: it was not exported by warp_humanoid")


class OnnxPolicy:
    """onnxruntime wrapper with the same call shape as the torch policy: obs (N, num_obs) -> actions."""

    def __init__(self, path: str | Path):
        import onnxruntime as ort

        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"policy {str(path)!r} does not exist")
        self.metadata = read_onnx_metadata(self.path)
        self.session = ort.InferenceSession(str(self.path), providers=["CPUExecutionProvider"])
        self.input_name = self.session.get_inputs()[0].name

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.session.run(None, {self.input_name: np.asarray(obs, dtype=np.float32)})[0]
