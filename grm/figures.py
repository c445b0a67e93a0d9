"""PNG figures without a display: matplotlib on the Agg backend, written atomically."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from grm.atomic import write_atomic  # noqa: E402

__all__ = ["plt", "save_png"]


def save_png(fig, path: Path) -> None:
    """Write `fig` to `path` as a PNG (atomically), then close it."""
    write_atomic(path, lambda tmp: fig.savefig(tmp, format="png", dpi=110, bbox_inches="tight"))
    plt.close(fig)
