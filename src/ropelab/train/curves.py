"""Per-epoch metrics: RUN/metrics.csv (readable without ropelab) and RUN/figures/curves.png.

Each row is one (epoch, split) pair; the columns are the fixed ones (epoch, step, split, loss),
then whatever metrics the method's `loss` reported (e.g. accuracy), then lr and seconds.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any

from ropelab.utils.io import atomic_write

FIXED = ("epoch", "step", "split", "loss")
TRAILING = ("lr", "seconds")


def columns(rows: list[dict[str, Any]]) -> list[str]:
    """Fixed columns, the methods' metric names in first-seen order, then lr and seconds."""
    extra: list[str] = []
    for row in rows:
        for key in row:
            if key not in FIXED and key not in TRAILING and key not in extra:
                extra.append(key)
    return [*FIXED, *extra, *TRAILING]


def write_metrics_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    """Rewrite the whole CSV atomically (it is small: two rows per epoch)."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns(rows), restval="", lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    with atomic_write(path, "w") as f:
        f.write(buf.getvalue())


def read_metrics_csv(path: Path) -> list[dict[str, Any]]:
    """Rows of a metrics.csv, numbers parsed (epoch and step as int); [] if there is none."""
    if not Path(path).is_file():
        return []
    rows = []
    with open(path, newline="") as f:
        for raw in csv.DictReader(f):
            row: dict[str, Any] = {}
            for key, value in raw.items():
                if key == "split":
                    row[key] = value
                elif value == "":
                    continue
                elif key in ("epoch", "step"):
                    row[key] = int(value)
                else:
                    row[key] = float(value)
            rows.append(row)
    return rows


def plot_curves(rows: list[dict[str, Any]], out_png: Path, title: str = "") -> None:
    """Train and held-out (test, or val) loss (and accuracy, when the method reports it)
    against epoch."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = ["loss"] + (["accuracy"] if any("accuracy" in r for r in rows) else [])
    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 3.6), squeeze=False)
    for ax, key in zip(axes[0], panels):
        for split, style in (("train", "-o"), ("test", "-s"), ("val", "-s")):  # held out
            pts = [(r["epoch"], r[key]) for r in rows
                   if r.get("split") == split and key in r and math.isfinite(r[key])]
            if pts:
                ax.plot(*zip(*pts), style, ms=3, label=split)
        ax.set_xlabel("epoch")
        ax.set_ylabel(key)
        ax.grid(alpha=0.3)
        ax.legend()
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    with atomic_write(out_png) as f:
        fig.savefig(f, format="png", dpi=100)
    plt.close(fig)
