"""The experiment scripts, run as modules from the repository root (`python -m experiments.NAME`)."""
