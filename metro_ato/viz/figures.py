"""Shared figure helpers: a headless backend and a safe save."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from metro_ato.cli.common import prepare_output  # noqa: E402


def new_figure(rows: int = 1, height: float = 4.0, sharex: bool = True):
    """A matplotlib figure on the Agg backend (no display needed)."""
    fig, axes = plt.subplots(rows, 1, figsize=(10, height * rows), sharex=sharex,
                             squeeze=False)
    return fig, [ax for ax in axes[:, 0]]


def save(fig, path: str) -> None:
    """Save a figure to `path` and close it."""
    out = prepare_output(path)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
