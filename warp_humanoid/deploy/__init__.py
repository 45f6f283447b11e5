"""Deployment: ONNX / TorchScript export with metadata, loading a policy for an environment, and
sim-to-sim in C MuJoCo. ``sim2sim`` imports neither Warp nor torch."""
