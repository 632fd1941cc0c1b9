"""The lift-off example runs headless and writes Figs. 3-6 and its summary."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[3] / "examples" / "liftoff.py"
FIGURES = ("fig3_flight_time.png", "fig4_com_path.png", "fig5_momentum.png", "fig6_frames.png")


def test_liftoff_example_writes_figures(tmp_path):
    spec = importlib.util.spec_from_file_location("liftoff_example", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    summary = module.main(["--out", str(tmp_path), "--step", "0.05"])
    for name in (*FIGURES, "liftoff_summary.json"):
        assert (tmp_path / name).stat().st_size > 200
    written = json.loads((tmp_path / "liftoff_summary.json").read_text())
    assert written["d_C"] == summary["d_C"]
    assert abs(summary["nominal"]["direction_error_deg"]) < 0.1
    assert abs(summary["nominal"]["momentum_error"]) < 0.005
