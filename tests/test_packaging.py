"""Packaging: the URDF ships in the repository and inside the wheel, and an installed wheel
finds it with the repository out of sight."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from pinhop import load_acrobot
from pinhop.robot.model import DEFAULT_URDF_PATH

REPO = Path(__file__).resolve().parents[1]
SHIPPED_URDF = REPO / "urdf" / "acrobot.urdf"
Q = [0.1, 0.2, 1.1, -0.4]


def test_shipped_urdf_exists_and_loads():
    assert SHIPPED_URDF.is_file()
    assert DEFAULT_URDF_PATH.is_file()
    assert load_acrobot(SHIPPED_URDF).model.nq == 4


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """A wheel built from the checkout (offline when the build backend is installed)."""
    out = tmp_path_factory.mktemp("wheel")
    command = [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out)]
    if importlib.util.find_spec("hatchling") is not None:
        command.append("--no-build-isolation")
    subprocess.run([*command, str(REPO)], check=True, cwd=out, timeout=120)
    (path,) = out.glob("pinhop-*.whl")
    return path


def test_wheel_contains_urdf_and_py_typed(wheel):
    with zipfile.ZipFile(wheel) as archive:
        names = set(archive.namelist())
        assert "pinhop/urdf/acrobot.urdf" in names
        assert "pinhop/py.typed" in names
        assert {"pinhop/__init__.py", "pinhop/robot/model.py", "pinhop/contact/laws.py"} <= names
        packaged = archive.read("pinhop/urdf/acrobot.urdf").decode()
    assert packaged == SHIPPED_URDF.read_text()


def test_installed_wheel_finds_its_urdf(wheel, tmp_path):
    """Install the wheel into a folder, import it from there with cwd outside the repo."""
    target = tmp_path / "site"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--no-deps",
            "-q",
            "--target",
            str(target),
            str(wheel),
        ],
        check=True,
        timeout=120,
    )
    script = (
        "import json, pinhop\n"
        "from pinhop.robot.model import DEFAULT_URDF_PATH\n"
        "robot = pinhop.load_acrobot()\n"
        "print(json.dumps({'module': pinhop.__file__, 'urdf': str(DEFAULT_URDF_PATH),\n"
        f"    'mass_matrix': robot.mass_matrix({Q}).tolist()}}))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(target)}
    run = subprocess.run(
        [sys.executable, "-c", script],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    )
    result = json.loads(run.stdout.strip().splitlines()[-1])
    assert Path(result["module"]).resolve().is_relative_to(target.resolve())
    urdf = Path(result["urdf"]).resolve()
    assert urdf == (target / "pinhop" / "urdf" / "acrobot.urdf").resolve()
    np.testing.assert_array_equal(result["mass_matrix"], load_acrobot().mass_matrix(Q))
