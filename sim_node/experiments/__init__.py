"""Headless experiments: runner, compiled kernel, variations, tuning, sweeps, parallel backends (pure)."""
