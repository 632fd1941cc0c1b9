"""The campaign's files: ``robustness.json`` (every trial, every push), ``robustness.csv`` (one row
per category) and ``robustness.png`` (survival by category and by disturbance size), and the
table as text.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

from pinhop.campaign.disturbances import (
    MU_LOW,
    PUSH_MAX,
    STEP_MAX,
)
from pinhop.campaign.runner import CSV_COLUMNS, Campaign

__all__ = ["format_table", "write_outputs"]
_SIZE_AXES = {  # the x axis of each category's survival-by-size panel: label, full range
    "model": ("largest |deviation| / its bound", 1.0),
    "push": ("push [N s] (each push: did its cycle pass?)", PUSH_MAX),
    "terrain": ("largest step [m]", STEP_MAX),
    "friction": ("1 - mu / mu_plan", 1.0 - MU_LOW),
}


def write_outputs(campaign: Campaign, out: str | Path) -> dict[str, Path]:
    """Write ``robustness.json``, ``robustness.csv`` and ``robustness.png`` into ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "json": out / "robustness.json",
        "csv": out / "robustness.csv",
        "figure": out / "robustness.png",
    }
    paths["json"].write_text(json.dumps(campaign.to_json(), indent=1))
    with paths["csv"].open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CSV_COLUMNS)
        writer.writeheader()
        writer.writerows(campaign.table())
    _figure(campaign).savefig(paths["figure"], dpi=120)
    return paths


def _figure(campaign: Campaign) -> Any:
    """Survival by category (bars) and, per category, by disturbance size (5 bins)."""
    from matplotlib.figure import Figure

    table = campaign.table()
    figure = Figure(figsize=(4 + 3 * len(table), 3.6), layout="constrained")
    axes = figure.subplots(1, 1 + len(table), squeeze=False)[0]
    names = [row["category"] for row in table]
    rates = [row["survived"] / row["trials"] for row in table]
    axes[0].bar(names, rates, color="tab:blue")
    for k, row in enumerate(table):
        axes[0].text(k, rates[k], f"{row['survived']}/{row['trials']}", ha="center", va="bottom")
    axes[0].set_ylim(0, 1.1)
    axes[0].set_ylabel("survived")
    axes[0].set_title(f"{campaign.cycles} cycles per trial")
    for ax, name in zip(axes[1:], names, strict=True):
        if name == "push":
            points = [(p["size"], p["survived"]) for p in campaign.pushes()]
        else:
            points = [(t.spec.size, t.survived) for t in campaign.trials if t.spec.category == name]
        xlabel, full = _SIZE_AXES[name]
        sizes = np.array([p[0] for p in points])
        passed = np.array([p[1] for p in points], dtype=float)
        edges = np.linspace(0.0, max(full, sizes.max()), 6)
        index = np.clip(np.digitize(sizes, edges) - 1, 0, 4)
        centres = 0.5 * (edges[1:] + edges[:-1])
        for b in range(5):
            inside = index == b
            if inside.any():
                ax.bar(centres[b], passed[inside].mean(), width=0.9 * (edges[1] - edges[0]))
                ax.text(centres[b], passed[inside].mean(), f"n={int(inside.sum())}", ha="center")
        ax.set_ylim(0, 1.1)
        ax.set_xlabel(xlabel)
        ax.set_title(name)
    return figure


def format_table(campaign: Campaign) -> str:
    """The per-category table as aligned text."""
    rows = [list(CSV_COLUMNS)]
    for row in campaign.table():
        rows.append([_cell(row[c]) for c in CSV_COLUMNS])
    widths = [max(len(r[k]) for r in rows) for k in range(len(CSV_COLUMNS))]
    return "\n".join("  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)) for r in rows)


def _cell(value: Any) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)
