"""What runs on the robot: the checkpoint reader, numpy inference and ONNX export.

This module imports numpy only, as every module of ``deploy`` does: the robot needs no JAX.
"""
