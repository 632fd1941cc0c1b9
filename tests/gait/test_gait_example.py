"""examples/gait.py runs headless from the plan cache and writes the gait's outputs."""

from __future__ import annotations

import importlib.util
import shutil
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "gait.py"


def test_gait_example_writes_animation_figures_and_summary(
    tmp_path, monkeypatch, gait_plan, gait_cache
):
    cache = tmp_path / "cache" / "pinhop"
    shutil.copytree(gait_cache, cache)  # the session's plan, so the example does not re-plan
    monkeypatch.setenv("XDG_CACHE_HOME", str(cache.parent))
    spec = importlib.util.spec_from_file_location("gait_example", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out = tmp_path / "out"
    summary = module.main(["--out", str(out), "--cycles", "1"])
    assert [c["outcome"] for c in summary["cycles"]] == ["ok"]
    assert (out / "gait.html").stat().st_size > 100_000
    assert len(list(out.glob("*.png"))) == 6
