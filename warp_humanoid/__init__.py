"""warp_humanoid: RL locomotion for a humanoid with simulated kinematic loop closures."""
