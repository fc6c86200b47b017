"""PNG plots of the long-term benchmark: success rates by level and method."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

PLOT_RATES = ("nav", "pick", "place", "longterm")


def plot_success(doc: dict[str, Any], methods: Sequence[str], out: Path) -> Path:
    """One panel per rate (nav, pick, place, long-term), bars per level and method; a rate
    without attempts is drawn as an empty slot marked n/a."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    levels = list(doc["levels"])
    fig, axes = plt.subplots(1, len(PLOT_RATES), figsize=(4 * len(PLOT_RATES), 3.6), sharey=True)
    width = 0.8 / max(1, len(methods))
    xs = np.arange(len(levels))
    for ax, rate in zip(axes, PLOT_RATES, strict=True):
        for j, m in enumerate(methods):
            vals = [doc["levels"][lv].get(m, {}).get(rate) for lv in levels]
            pos = xs + (j - (len(methods) - 1) / 2) * width
            ax.bar(pos, [0.0 if v is None else v for v in vals], width, label=m)
            for p, v in zip(pos, vals, strict=True):
                ax.text(p, 0.02 if v is None else v + 0.02, "n/a" if v is None else f"{v:.2f}",
                        ha="center", fontsize=7)  # fmt: skip
        ax.set_xticks(xs, levels)
        ax.set_ylim(0, 1.1)
        ax.set_title(rate)
    axes[0].set_ylabel("success rate")
    axes[-1].legend(fontsize=8)
    fig.suptitle("dovsg bench longterm: success by change level and method")
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


__all__ = ["plot_success"]
