"""What runs on the robot: the checkpoint reader, numpy inference and ONNX export.

Imports no JAX.
"""
