"""Performance measurements of jaxuwb against named baselines (run as ``python -m benchmarks.<name>``)."""
