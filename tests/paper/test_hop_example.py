"""examples/hop.py: one controlled hop (lift-off, flight, touchdown) runs headless and meets
its purposes in the real simulation."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "hop.py"


def test_hop_example_lands_in_the_planned_posture(tmp_path):
    spec = importlib.util.spec_from_file_location("hop_example", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    summary = module.main(["--out", str(tmp_path)])
    assert abs(summary["liftoff_direction_deg"] - 60.0) < 0.1
    assert all(
        abs(a - b) < 0.2
        for a, b in zip(summary["touchdown_posture_deg"], (120.0, 30.0), strict=True)
    )
    impulse = summary["impulse"]
    assert impulse[1] > 0 and abs(impulse[0]) <= 1.0 * impulse[1]  # compressive, inside mu = 1
    assert math.isfinite(summary["momentum_about_foot_after_impact"])
    assert (tmp_path / "hop.png").stat().st_size > 10_000
    assert (tmp_path / "hop.html").stat().st_size > 100_000
