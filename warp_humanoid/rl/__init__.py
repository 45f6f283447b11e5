"""Learning: PPO presets and train config (RSL-RL 5.5), the PPO update classes, the runner,
data-parallel training, mirror symmetry and warm starts between tasks and model variants."""
