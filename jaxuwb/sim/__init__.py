"""The simulator: environment config and numbers, actuation, dynamics, reward, scenarios, robot files.

Numbers are traced; structure (N, H, T, model kinds) is static, so one program serves a sweep.
"""
