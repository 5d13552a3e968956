"""Training: the Brax env and its wrapper, the networks, SAC, presets and resume.

The only layer that imports brax, flax or optax.
"""
