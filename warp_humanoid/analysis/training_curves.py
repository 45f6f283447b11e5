"""Training curves from the TensorBoard logs of ``scripts/train.py`` (the paper's Figs. 11, 24, 25).

RSL-RL writes scalars such as ``Train/mean_reward`` (mean return of the episodes that ended
during an iteration), ``Train/mean_episode_length`` [control steps] and one
``Episode_Reward/<term>`` per reward term (mean per-step value, weighted). The x axis here is
environment steps: iteration x worlds x steps per world, read from the run's ``config.json`` so
runs with different world counts line up (the paper plots against timesteps too).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass
class Curve:
    """One scalar of one run: ``steps`` (environment steps) and ``values``."""
    label: str
    tag: str
    steps: np.ndarray
    values: np.ndarray


def steps_per_iteration(run_dir: str | Path) -> int:
    """Environment steps of one learning iteration (all ranks), from the run's config.json."""
    path = Path(run_dir) / "config.json"
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found: is {run_dir!r} a run directory written by scripts/train.py?")
    cfg = json.loads(path.read_text())
    return int(cfg["num_envs"]) * int(cfg.get("world_size", 1)) * int(cfg["train_cfg"]["num_steps_per_env"])


def read_scalars(run_dir: str | Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """tag -> (iterations, values) of every scalar in the run's event files (later files win)."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    files = sorted(Path(run_dir).glob("events.out.tfevents.*"))
    if not files:
        raise FileNotFoundError(f"no TensorBoard event files in {run_dir!r}")
    merged: dict[str, dict[int, float]] = {}
    for f in files:
        acc = EventAccumulator(str(f), size_guidance={"scalars": 0})
        acc.Reload()
        for tag in acc.Tags()["scalars"]:
            merged.setdefault(tag, {}).update({e.step: e.value for e in acc.Scalars(tag)})
    return {tag: (np.array(sorted(v), dtype=np.int64), np.array([v[k] for k in sorted(v)], dtype=np.float64))
            for tag, v in merged.items()}


def load_curve(run_dir: str | Path | list[str | Path], tag: str, label: str | None = None) -> Curve:
    """``tag`` of one run. A list of directories is one run in segments, each resumed from the
    previous one's checkpoint (``train.py --resume`` into a new ``--log-dir``): RSL-RL numbers
    the iterations of a resumed run on from the checkpoint's, so the segments join on one axis.
    Segments may differ in worlds or steps per iteration (a CPU stage, then a GPU one): each
    iteration counts the environment steps of its own segment; iterations before the first
    segment's first logged one are counted at that segment's rate."""
    dirs = [run_dir] if isinstance(run_dir, (str, Path)) else list(run_dir)
    if not dirs:
        raise ValueError("load_curve needs at least one run directory")
    steps, values = [], []
    last_it, last_step = None, 0
    for d in dirs:
        scalars = read_scalars(d)
        if tag not in scalars:
            raise KeyError(f"run {str(d)!r} has no scalar {tag!r}; it has: {', '.join(sorted(scalars))}")
        it, vals = scalars[tag]
        if not it.size:
            continue
        per_it = steps_per_iteration(d)
        if last_it is None:
            x = it * per_it
        elif it[0] <= last_it:
            raise ValueError(f"segment {str(d)!r} starts at iteration {it[0]}, not after the previous "
                             f"segment's last ({last_it}): give the segments in the order they ran")
        else:
            x = last_step + (it - last_it) * per_it
        steps.append(x)
        values.append(vals)
        last_it, last_step = int(it[-1]), int(x[-1])
    return Curve(label or Path(dirs[0]).name, tag, np.concatenate(steps).astype(np.int64),
                 np.concatenate(values).astype(np.float64))


def smooth(values: np.ndarray, window: int) -> np.ndarray:
    """Trailing moving average over ``window`` points (window 1 returns the values)."""
    if window < 1:
        raise ValueError(f"smoothing window must be >= 1, got {window}")
    c = np.cumsum(np.insert(np.asarray(values, dtype=np.float64), 0, 0.0))
    out = np.empty(len(values))
    for i in range(len(values)):
        lo = max(0, i + 1 - window)
        out[i] = (c[i + 1] - c[lo]) / (i + 1 - lo)
    return out


def plot_curves(curves: list[Curve], out: str | Path, title: str = "", window: int = 1):
    """One panel per tag, one line per run label; runs sharing a label (seeds) are drawn as their
    mean with a min-max band over the common step range, as the paper's Fig. 11 does."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tags = list(dict.fromkeys(c.tag for c in curves))
    fig, axes = plt.subplots(len(tags), 1, figsize=(6.4, 2.6 * len(tags)), squeeze=False)
    for ax, tag in zip(axes[:, 0], tags):
        by_label: dict[str, list[Curve]] = {}
        for c in curves:
            if c.tag == tag:
                by_label.setdefault(c.label, []).append(c)
        for label, group in by_label.items():
            n = min(len(c.steps) for c in group)
            x = group[0].steps[:n] / 1e6
            ys = np.stack([smooth(c.values[:n], window) for c in group])
            line, = ax.plot(x, ys.mean(axis=0), label=label if len(group) == 1 else f"{label} ({len(group)} seeds)")
            if len(group) > 1:
                ax.fill_between(x, ys.min(axis=0), ys.max(axis=0), color=line.get_color(), alpha=0.2)
        ax.set_ylabel(tag.split("/")[-1])
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[-1, 0].set_xlabel("environment steps [M]")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
