"""The touchdown example runs headless and writes Fig. 9, the contact and angle plots."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[3] / "examples" / "touchdown.py"


def test_touchdown_example_writes_figures(tmp_path):
    spec = importlib.util.spec_from_file_location("touchdown_example", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    summary = module.main(["--out", str(tmp_path), "--duration", "3.0"])
    names = (
        "fig9_phase_a_frames.png",
        "touchdown_contact.png",
        "touchdown_angles.png",
        "touchdown_summary.json",
    )
    for name in names:
        assert (tmp_path / name).stat().st_size > 200
    written = json.loads((tmp_path / "touchdown_summary.json").read_text())
    assert written["theta_eq_deg"] == summary["theta_eq_deg"]
    assert summary["events"] == []
    assert summary["normal_margin"] >= 0.0
    assert summary["max_friction_ratio"] <= 1.0
