"""The safety layer, one concept in one folder; its files sit in different layers.

=====================  =========================================================================
:mod:`.barrier`        the UWB barrier filter on the commands, and its tunings (numpy: the robot's)
:mod:`.monitor`        the collision monitor on a proximity ring's raw returns (numpy: the robot's)
:mod:`.shielding`      both on any controller, in JAX: :func:`~.shielding.shielded`
:mod:`.tuning`         the barrier's and the monitor's tuning rules, on training episodes only
=====================  =========================================================================

This file imports nothing, so that the robot's path (``barrier``, ``monitor``) runs without JAX.
"""
