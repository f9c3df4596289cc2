"""Deployment: the policy exported to ONNX, and a fixed-rate runtime loop behind a small robot
interface (joint states and an object pose in, joint targets out) with safety checks and the paper's
failure taxonomy."""
