"""Geometry of the anchor array: layouts, GDOP, the localization loss.

Pure jax and numpy, differentiable, no randomness.
"""
