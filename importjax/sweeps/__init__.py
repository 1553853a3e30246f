"""Many runs at once: the sweep spec, its plan, compiled group runs per backend, records and selection."""
