"""Deployment: zero-shot transfer, the 50 Hz ONNX control loop, the joint-limit layer on robots."""
