"""The robot: its specification (single source of truth), public names, generated MJCF, the
closed-form linkage kinematics (Sect. 2.3) and the Warp geometry helpers."""
