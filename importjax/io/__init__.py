"""Runs on disk: run directories, checkpoints, results files, tables and plots, trained policies."""
