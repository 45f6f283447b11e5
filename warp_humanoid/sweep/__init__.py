"""Sweeps: many training runs per lease (tasks x seeds x a grid of typed overrides), each exported,
evaluated with its task's own evaluation in C MuJoCo, ranked on a leaderboard and, with
``--promote``, the best of each task copied into ``policies/``: plan, training, evaluation,
leaderboard, promote; ``warp-humanoid sweep`` (``cli/sweep.py``) runs them."""
