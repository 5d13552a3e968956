"""Assessment: rollouts, metrics, tuning rules and plots."""
