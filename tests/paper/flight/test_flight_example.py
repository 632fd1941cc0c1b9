"""The flight example runs headless and writes Figs. 7 and 8 and its summary."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[3] / "examples" / "flight.py"


def test_flight_example_writes_figures(tmp_path):
    spec = importlib.util.spec_from_file_location("flight_example", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    summary = module.main(["--out", str(tmp_path)])
    for name in ("fig7_flight_angles.png", "fig8_flight_frames.png", "flight_summary.json"):
        assert (tmp_path / name).stat().st_size > 200
    assert json.loads((tmp_path / "flight_summary.json").read_text())["t_f"] == summary["t_f"]
    assert max(abs(e) for e in summary["touchdown_error_deg"]) < 0.2
