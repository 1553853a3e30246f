"""Flax modules of the paper's appendix B.2, the action heads, and the sampling and belief helpers."""
