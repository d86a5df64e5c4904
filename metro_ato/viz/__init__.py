"""Plots (matplotlib, Agg backend): an edge like the loaders, never used by the core."""
