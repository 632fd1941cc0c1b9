"""The meshcat views in a real browser: headless Chromium with software WebGL.

The HTML animation is opened offline (every host name resolves to nothing) on a copy with an
injected script that seeks the animation (shared/DESIGN.md); the screenshots must show the
robot in the side view (x to the right, z up), its contact-force arrow and phase label, and the
robot must have moved between two animation times as the trajectory says. The live viewer's
page, served by its meshcat server, must show the frame it was sent.
"""

from __future__ import annotations

import html
import json
import math
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import pinhop
from pinhop.viz import LiveViewer, write_html

pytestmark = pytest.mark.filterwarnings("ignore:zmq.eventloop.ioloop is deprecated")

WIDTH, HEIGHT = 800, 600
LAUNCH_TIMEOUT = 30.0  # [s] per browser launch
MIN_PIXELS = {"link1": 300, "link2": 300, "force": 80}  # a 1 m link is > 1000 pixels here
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--no-first-run",
    "--disable-background-networking",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-component-update",
    "--disable-sync",
    "--disable-quic",
    "--hide-scrollbars",
    f"--window-size={WIDTH},{HEIGHT}",
)


def find_chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome", "/usr/bin/chromium"):
        found = shutil.which(name)
        if found:
            return found
    return None


CHROMIUM = find_chromium()
requires_chromium = pytest.mark.skipif(
    CHROMIUM is None,
    reason="no Chromium executable (chromium, chromium-browser, google-chrome) on PATH; "
    ".ci/run installs Debian's chromium",
)


def screenshot(url: str, out: Path, profile: Path, *extra: str) -> np.ndarray:
    """Screenshot a page in a fresh headless Chromium; the RGB pixels (HEIGHT, WIDTH, 3)."""
    command = [CHROMIUM, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", f"--screenshot={out}"]
    result = subprocess.run(
        [*command, *extra, url], capture_output=True, text=True, timeout=LAUNCH_TIMEOUT
    )
    assert result.returncode == 0 and out.is_file(), result.stderr[-2000:]
    return np.asarray(Image.open(out).convert("RGB")).astype(int)


def seek_copy(html: Path, time: float, out: Path) -> Path:
    """A copy of the animation paused at ``time`` [s] (meshcat's static page exposes
    ``viewer``)."""
    seek = f"<script>viewer.animator.pause(); viewer.animator.seek({time}); viewer.set_dirty();"
    out.write_text(html.read_text().replace("</body>", f"{seek}</script>\n</body>"))
    return out


def masks(pixels: np.ndarray) -> dict[str, np.ndarray]:
    """Pixels of link 1 (blue), link 2 (orange), the force arrow (green), text (dark)."""
    r, g, b = pixels[..., 0], pixels[..., 1], pixels[..., 2]
    return {
        "link1": (b > 100) & (b - r > 60) & (b - g > 40),
        "link2": (r > 120) & (r - b > 80) & (r - g > 40),
        "force": (g > 90) & (g - r > 50) & (g - b > 40),
        "dark": (r < 70) & (g < 70) & (b < 70),
    }


@pytest.fixture(scope="module")
def robot() -> pinhop.Acrobot:
    return pinhop.load_acrobot()


T_UPRIGHT, T_LEANING = 0.0, 1.5


@pytest.fixture(scope="module")
def animation(robot, tmp_path_factory) -> Path:
    """Upright at t = 0, then translating to +x while link 1 turns counter-clockwise."""
    t = np.linspace(0.0, 2.0, 81)
    q = np.column_stack([0.5 * t, 0 * t, math.pi / 2 + 0.3 * t, 0 * t])
    lam = np.tile([0.0, robot.total_mass * 9.81], (t.size, 1))
    folder = tmp_path_factory.mktemp("browser")
    return write_html(robot, t, q, folder / "gait.html", lam=lam, phase=["stance"] * t.size)


@pytest.fixture(scope="module")
def shots(animation) -> dict[float, np.ndarray]:
    folder = animation.parent
    pixels = {}
    for time in (T_UPRIGHT, T_LEANING):
        page = seek_copy(animation, time, folder / f"seek_{time}.html")
        offline = "--host-resolver-rules=MAP * ~NOTFOUND"
        png = folder / f"shot_{time}.png"
        pixels[time] = screenshot(page.as_uri(), png, folder / f"profile_{time}", offline)
    return pixels


def pixel_coordinates(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(column, height above the image bottom) of the pixels of a mask."""
    rows, columns = np.nonzero(mask)
    return columns.astype(float), (mask.shape[0] - rows).astype(float)


@requires_chromium
def test_robot_is_drawn_in_the_side_view(shots):
    for time, pixels in shots.items():
        found = masks(pixels)
        for part, least in MIN_PIXELS.items():
            assert found[part].sum() > least, f"{part} at t={time}: {found[part].sum()} pixels"
    columns, heights = pixel_coordinates(masks(shots[T_UPRIGHT])["link1"])
    assert np.ptp(heights) > 8 * np.ptp(columns), "link 1 at 90 deg must be drawn vertical"
    columns, heights = pixel_coordinates(masks(shots[T_LEANING])["link1"])
    slope = np.polyfit(heights, columns, 1)[0]  # columns per height: dx/dz = cot(theta1)
    theta1 = math.pi / 2 + 0.3 * T_LEANING
    assert slope == pytest.approx(1.0 / math.tan(theta1), rel=0.15), "link 1 must lean to -x"


@requires_chromium
def test_robot_moved_between_the_two_times(shots):
    before, after = shots[T_UPRIGHT], shots[T_LEANING]
    changed = np.abs(before - after).max(axis=2) > 40
    assert changed.mean() > 0.003, f"only {changed.sum()} pixels changed"
    foot = {}
    for time, pixels in shots.items():
        columns, heights = pixel_coordinates(masks(pixels)["link1"])
        low = heights < np.percentile(heights, 5)
        foot[time] = columns[low].mean()
    assert foot[T_LEANING] - foot[T_UPRIGHT] > 20, f"foot columns {foot}: expected a move to +x"


@requires_chromium
def test_phase_label_is_drawn_above_the_robot(shots):
    for pixels in shots.values():
        dark = masks(pixels)["dark"]
        dark[:30, WIDTH - 260 :] = False  # meshcat's "Open Controls" bar
        top_band = dark[: HEIGHT // 6]
        assert top_band.sum() > 200, f"{top_band.sum()} dark pixels in the label band"


@requires_chromium
def test_live_viewer_page_shows_the_frame(robot, tmp_path):
    with LiveViewer(robot) as viewer:
        viewer.show(np.array([0.0, 0.0, 2.0, -0.6]), np.array([0.0, 19.62]), "stance")
        pixels = screenshot(
            viewer.url, tmp_path / "live.png", tmp_path / "profile", "--virtual-time-budget=3000"
        )
        process = viewer.server_process
    assert process.poll() is not None
    found = masks(pixels)
    for part, least in MIN_PIXELS.items():
        assert found[part].sum() > least, f"{part}: {found[part].sum()} pixels"
    columns, heights = pixel_coordinates(found["link1"])
    slope = np.polyfit(heights, columns, 1)[0]
    assert slope == pytest.approx(1.0 / math.tan(2.0), rel=0.15)


@requires_chromium
def test_animation_loops_forever_in_the_browser(animation, tmp_path):
    """The page's animator holds one action per animated node, set to repeat without end."""
    probe = (
        "<script>const a = viewer.animator; document.title = JSON.stringify({actions: "
        "a.actions.length, duration: a.duration, repetitions: String(a.actions[0].repetitions),"
        " loop: a.actions[0].loop});</script>"
    )
    page = tmp_path / "probe.html"
    page.write_text(animation.read_text().replace("</body>", f"{probe}\n</body>"))
    command = [CHROMIUM, *CHROMIUM_FLAGS, f"--user-data-dir={tmp_path / 'profile'}", "--dump-dom"]
    result = subprocess.run(
        [*command, page.as_uri()], capture_output=True, text=True, timeout=LAUNCH_TIMEOUT
    )
    title = re.search(r"<title>(.*?)</title>", result.stdout)
    assert title, result.stderr[-2000:]
    state = json.loads(html.unescape(title.group(1)))
    assert state["repetitions"] == "Infinity"
    assert state["loop"] == 2201  # THREE.LoopRepeat
    assert state["duration"] == pytest.approx(2.0)  # 61 frames at 30 fps
    assert state["actions"] >= 7  # four visuals, the arrow (3 nodes), two labels
