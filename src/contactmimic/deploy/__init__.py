"""Deployment: the exported ONNX policy run as a robot runs it, from its files alone
(numpy, MuJoCo and onnxruntime; no torch, no warp). docs/deploy.md."""
