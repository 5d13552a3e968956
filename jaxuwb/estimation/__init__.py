"""Estimators: the per-step NLLS fix, the Monte-Carlo GDOP.

They see ranges (and, for a tracker, odometry) only, never the truth, and import nothing of ``sim``.
"""
