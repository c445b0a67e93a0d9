"""PNG plots of the stats report (matplotlib, no display needed)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from grm.figures import plt, save_png


def _bin_edges(n: int) -> np.ndarray:
    return np.linspace(-1, 1, n + 1)


def hop_histogram(stats: dict[str, Any], path: Path) -> None:
    n = stats["hop_bins"]
    edges = _bin_edges(n)
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.bar(edges[:-1], stats["hop_histogram"], width=2 / n, align="edge", color="#4c72b0", alpha=0.6, label="all")
    for source, counts in stats["hop_histogram_by_source"].items():
        ax.step(edges, [*counts, counts[-1]], where="post", label=source)
    ax.set(xlabel="hop label H", ylabel="pairs", title="Hop labels per stratum (zero-hop anchors excluded)")
    ax.legend(fontsize=8)
    save_png(fig, path)


def gap_histogram(stats: dict[str, Any], path: Path) -> None:
    counts = stats["gap_histogram"]
    fig, ax = plt.subplots(figsize=(8, 3))
    ax.bar(range(len(counts)), counts, color="#55a868")
    ax.set(xlabel="gap |q - p| in sampled states", ylabel="pairs", title="Temporal gaps")
    save_png(fig, path)


def grid_heatmap(grid: list[list[int]], title: str, path: Path, cmap: str) -> None:
    values = np.asarray(grid)
    n_hop, n_gap = values.shape
    fig, ax = plt.subplots(figsize=(8, 3))
    image = ax.imshow(values.T, aspect="auto", origin="lower", cmap=cmap, extent=(-1, 1, -0.5, n_gap - 0.5))
    ax.set(xlabel="hop label H", ylabel="gap bin", title=title, yticks=range(n_gap))
    fig.colorbar(image, ax=ax, label="pairs")
    save_png(fig, path)
