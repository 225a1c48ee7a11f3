"""Real-time simulation node: integrates the shared physics model (numeric back end)."""
