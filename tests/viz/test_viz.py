"""The meshcat views: the HTML animation's content against the robot's kinematics, its
self-containment, and the live viewer's server life cycle."""

from __future__ import annotations

import base64
import math
import os
import re
from types import SimpleNamespace

import numpy as np
import pytest
import umsgpack

import pinhop
from pinhop.viz import LiveViewer, ViewerError, write_html, write_trajectory_html

FPS = 25.0
pytestmark = pytest.mark.filterwarnings("ignore:zmq.eventloop.ioloop is deprecated")


def synthetic_trajectory(duration: float = 2.0, samples: int = 137) -> SimpleNamespace:
    """The robot swinging and translating, airborne in the middle third (uneven sampling)."""
    s = np.linspace(0.0, 1.0, samples)
    t = duration * s**1.3
    height = np.where((t > duration / 3) & (t < 2 * duration / 3), 0.2, 0.0)
    q = np.column_stack(
        [0.4 * t, height, math.pi / 2 + 0.5 * np.sin(1.5 * t), 0.9 * np.sin(2.0 * t)]
    )
    phase = np.where(height > 0, "flight", "stance")
    stance = (phase == "stance")[:, None]
    lam = np.where(stance, np.column_stack([4.0 * np.cos(3 * t), 19.62 + 6.0 * np.sin(t)]), 0.0)
    return SimpleNamespace(t=t, q=q, lam=lam, phase=list(phase))


def html_commands(html: str) -> list[dict]:
    """The meshcat commands packed in a pinhop HTML file, in replay order."""
    packed = re.findall(r'pinhop_command\("([A-Za-z0-9+/=]+)"\)', html)
    return [umsgpack.unpackb(base64.b64decode(p)) for p in packed]


def tracks(commands: list[dict]) -> dict[tuple[str, str], list]:
    """(node path, property) -> keyframe values of the (single) animation."""
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    return {
        (entry["path"], track["name"]): [key["value"] for key in track["keys"]]
        for entry in animation["animations"]
        for track in entry["clip"]["tracks"]
    }


@pytest.fixture(scope="module")
def robot() -> pinhop.Acrobot:
    return pinhop.load_acrobot()


@pytest.fixture(scope="module")
def trajectory() -> SimpleNamespace:
    return synthetic_trajectory()


@pytest.fixture(scope="module")
def html(robot, trajectory, tmp_path_factory) -> str:
    path = tmp_path_factory.mktemp("viz") / "sub" / "gait.html"
    written = write_trajectory_html(robot, trajectory, path, fps=FPS)
    assert written == path and path.is_file()
    return path.read_text()


def test_html_is_self_contained(html):
    scripts = re.findall(r"<script[^>]*>", html)
    assert scripts and all("src" not in tag for tag in scripts), scripts
    assert not re.search(r"""(src|href)\s*=\s*["']?\s*(https?:)?//""", html)
    assert not re.search(r"url\(\s*['\"]?https?://", html)
    assert "fetch(" not in html.split("</script>", 1)[1]  # commands replay synchronously
    assert "MeshCat.Viewer" in html


def test_frame_count_rate_and_loop(html, trajectory):
    commands = html_commands(html)
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    expected = math.floor((trajectory.t[-1] - trajectory.t[0]) * FPS) + 1
    assert expected == 51
    for entry in animation["animations"]:
        assert entry["clip"]["fps"] == FPS
        for track in entry["clip"]["tracks"]:
            assert [key["time"] for key in track["keys"]] == list(range(expected))
    assert animation["options"]["repetitions"] == math.inf
    assert animation["options"]["play"] is True


def test_animation_matches_kinematics(html, robot, trajectory):
    """Each frame places link 2's cylinder at the elbow-tip midpoint of q(t_k) interpolated."""
    values = tracks(html_commands(html))
    positions = np.array(values[("/meshcat/pinhop/robot/visuals/link2_0", ".position")])
    times = np.arange(positions.shape[0]) / FPS
    for k in (0, 17, 33, 50):
        q = np.array([np.interp(times[k], trajectory.t, trajectory.q[:, j]) for j in range(4)])
        _, elbow, tip = robot.points(q)
        midpoint = 0.5 * (elbow + tip)
        np.testing.assert_allclose(positions[k][[0, 2]], midpoint, atol=1e-12)
        assert positions[k][1] == 0.0
    foot = np.array(values[("/meshcat/pinhop/robot/visuals/link1_1", ".position")])
    np.testing.assert_allclose(foot[:, 0], 0.4 * times, atol=1e-12)


def test_force_arrow_and_phase_labels(html, robot, trajectory):
    values = tracks(html_commands(html))
    times = np.arange(51) / FPS
    held = np.searchsorted(trajectory.t, times, side="right") - 1
    phases = [trajectory.phase[i] for i in held]
    stance = [name == "stance" for name in phases]
    assert any(stance) and not all(stance)
    # label nodes are numbered in order of first appearance: stance (0), flight (1)
    assert values[("/meshcat/pinhop/phase/0", ".visible")] == stance
    assert values[("/meshcat/pinhop/phase/1", ".visible")] == [not s for s in stance]
    lam = np.column_stack([np.interp(times, trajectory.t, trajectory.lam[:, j]) for j in (0, 1)])
    arrow_visible = values[("/meshcat/pinhop/force", ".visible")]
    assert arrow_visible == list(np.linalg.norm(lam, axis=1) > 1e-9)
    quaternions = values[("/meshcat/pinhop/force", ".quaternion")]
    arrow_origin = values[("/meshcat/pinhop/force", ".position")]
    head = values[("/meshcat/pinhop/force/head", ".position")]
    weight = robot.total_mass * 9.81
    for k in np.flatnonzero(arrow_visible)[::7]:
        x, y, z, w = quaternions[k]  # three.js order
        rotation = pinhop_rotation(w, x, y, z)
        direction = rotation @ np.array([0.0, 1.0, 0.0])  # the arrow's local axis
        np.testing.assert_allclose(direction[[0, 2]], lam[k] / np.linalg.norm(lam[k]), atol=1e-9)
        assert abs(direction[1]) < 1e-12
        foot = robot.foot_position(
            np.array([np.interp(times[k], trajectory.t, trajectory.q[:, j]) for j in range(4)])
        )
        np.testing.assert_allclose(np.array(arrow_origin[k])[[0, 2]], foot, atol=1e-12)
        length = head[k][1] + 0.03  # shaft plus the head's half length
        assert length == pytest.approx(0.4 * np.linalg.norm(lam[k]) / weight, rel=1e-9)


def pinhop_rotation(w: float, x: float, y: float, z: float) -> np.ndarray:
    """Rotation matrix of a unit quaternion."""
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def test_camera_is_the_side_view(html):
    commands = html_commands(html)
    (camera,) = [c for c in commands if c["path"] == "/Cameras/default/rotated/<object>"]
    assert camera["property"] == "position"
    x, y, z = camera["value"]
    assert x == 0.0 and y == 0.0 and z > 2.0  # on the camera frame's z axis: world -y
    for name in ("/Grid", "/Axes"):
        (hidden,) = [c for c in commands if c["path"] == name]
        assert hidden["value"] is False


def test_no_force_no_phase_and_single_frame(robot, tmp_path):
    q = np.array([[0.0, 0.0, math.pi / 2, 0.3]])
    commands = html_commands(write_html(robot, np.zeros(1), q, tmp_path / "one.html").read_text())
    paths = {c["path"] for c in commands}
    assert not any("force" in p or "phase" in p for p in paths)
    values = tracks(commands)
    assert len(values[("/meshcat/pinhop/robot/visuals/link1_0", ".position")]) == 1


def test_follow_camera_for_a_long_motion(robot, tmp_path):
    t = np.linspace(0.0, 4.0, 41)
    q = np.column_stack([1.5 * t, 0 * t, np.full_like(t, math.pi / 2), 0 * t])
    values = tracks(html_commands(write_html(robot, t, q, tmp_path / "long.html").read_text()))
    offset = np.array(values[("/meshcat/pinhop", ".position")])  # the scene shifts by -CoM x
    assert offset.shape == (121, 3)
    com_x = np.array([robot.com(qk)[0] for qk in q])  # the 30 fps frame 3 k is sample k
    np.testing.assert_allclose(-offset[::3, 0], com_x, atol=1e-9)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"q": np.zeros((5, 3))}, "q.shape"),
        ({"t": np.array([0.0, 2.0, 1.0, 3.0, 4.0])}, "non-decreasing"),
        ({"lam": np.zeros((5, 3))}, "lam.shape"),
        ({"phase": ["stance"] * 4}, "len(phase)"),
        ({"fps": 0.0}, "fps=0.0"),
        ({"force_scale": -1.0, "lam": np.ones((5, 2))}, "force_scale=-1.0"),
    ],
)
def test_bad_input_names_the_value(robot, tmp_path, kwargs, message):
    arguments = {"t": np.arange(5.0), "q": np.zeros((5, 4))} | kwargs
    with pytest.raises(ViewerError, match=re.escape(message)):
        write_html(robot, path=tmp_path / "bad.html", **arguments)


def server_commands(viewer: LiveViewer) -> list[dict]:
    """The scene the live server holds (what a browser opening the URL receives)."""
    html = viewer.static_html()
    packed = re.findall(r"base64,([A-Za-z0-9+/=]+)\"", html)
    return [umsgpack.unpackb(base64.b64decode(p)) for p in packed]


def test_live_viewer_shows_a_frame_and_is_cleaned_up(robot, capsys):
    q = np.array([0.3, 0.0, 1.1, 0.7])
    with LiveViewer(robot) as viewer:
        process = viewer.server_process
        assert process.poll() is None
        assert process.pid in _meshcat_servers()
        assert viewer.url.startswith("http://127.0.0.1:")
        assert viewer.url in capsys.readouterr().out
        viewer.show(q, np.array([2.0, 19.0]), "stance")
        state = {c["path"]: c for c in server_commands(viewer) if c["type"] == "set_transform"}
        matrix = np.array(state["/meshcat/pinhop/robot/visuals/link2_0"]["matrix"]).reshape(4, 4).T
        _, elbow, tip = robot.points(q)
        np.testing.assert_allclose(matrix[[0, 2], 3], 0.5 * (elbow + tip), atol=1e-12)
        visible = {
            c["path"]: c["value"]
            for c in server_commands(viewer)
            if c["type"] == "set_property" and c["property"] == "visible"
        }
        assert visible["/meshcat/pinhop/phase/0"] is True  # ("stance", "flight") by default
        assert visible["/meshcat/pinhop/phase/1"] is False
        with pytest.raises(ViewerError, match="phase='hop'"):
            viewer.show(q, phase="hop")
    assert process.poll() is not None  # killed
    assert process.pid not in _meshcat_servers()
    assert viewer.server_process is None
    viewer.close()  # idempotent
    with pytest.raises(ViewerError, match="closed"):
        viewer.show(q)


def test_live_viewer_is_killed_when_the_block_raises(robot):
    with pytest.raises(RuntimeError, match="boom"), LiveViewer(robot) as viewer:
        process = viewer.server_process
        raise RuntimeError("boom")
    assert process.poll() is not None


def test_live_play_ends_on_the_last_frame(robot):
    traj = synthetic_trajectory(duration=0.5, samples=20)
    with LiveViewer(robot) as viewer:
        viewer.play(traj.t, traj.q, traj.lam, traj.phase, speed=2.0)
        state = {c["path"]: c for c in server_commands(viewer) if c["type"] == "set_transform"}
    matrix = np.array(state["/meshcat/pinhop/robot/visuals/link1_1"]["matrix"]).reshape(4, 4).T
    np.testing.assert_allclose(matrix[[0, 2], 3], traj.q[-1, :2], atol=1e-12)


def test_frames_drawing_is_the_kinematics(robot, trajectory):
    from pinhop.viz.figures import frame_indices, plot_frames

    ax = plot_frames(robot, trajectory.q, t=trajectory.t, count=6)
    indices = frame_indices(len(trajectory.t), 6, trajectory.t)
    assert len(indices) == 6
    np.testing.assert_allclose(
        trajectory.t[indices], np.linspace(0.0, trajectory.t[-1], 6), atol=0.03
    )
    lines = ax.get_lines()[:-1]  # the ground line is drawn last
    assert len(lines) == 3 * 6
    for j, k in enumerate(indices):
        foot, elbow, tip = robot.points(trajectory.q[k])
        link1, link2 = lines[3 * j].get_xydata(), lines[3 * j + 1].get_xydata()
        np.testing.assert_allclose(link1, [foot, elbow], atol=1e-12)
        np.testing.assert_allclose(link2, [elbow, tip], atol=1e-12)
    ax = plot_frames(robot, trajectory.q, t=trajectory.t, count=6, com=True)
    path, crosses = ax.get_lines()[18:20]
    com = np.array([robot.com(q) for q in trajectory.q])
    np.testing.assert_allclose(path.get_xydata(), com, atol=1e-12)
    np.testing.assert_allclose(crosses.get_xydata(), com[indices], atol=1e-12)


def test_com_path_and_angles_figures(robot, trajectory, tmp_path):
    from pinhop.viz.figures import plot_angles, plot_com_path, save_figure, trajectory_figure

    ax = plot_com_path(robot, trajectory.q, phase=trajectory.phase)
    drawn = np.vstack([line.get_xydata() for line in ax.get_lines()[:-1]])  # minus the ground
    com = np.array([robot.com(q) for q in trajectory.q])
    assert {tuple(p) for p in np.round(drawn, 12)} == {tuple(p) for p in np.round(com, 12)}
    ax = plot_angles(trajectory.t, trajectory.q, phase=trajectory.phase)
    theta1, theta2 = ax.get_lines()[:2]
    np.testing.assert_allclose(theta1.get_ydata(), np.degrees(trajectory.q[:, 2]))
    np.testing.assert_allclose(theta2.get_ydata(), np.degrees(trajectory.q[:, 3]))
    assert len(ax.patches) == 3  # stance, flight, stance
    assert [p.get_label() for p in ax.patches[:2]] == ["stance", "flight"]
    path = save_figure(trajectory_figure(robot, trajectory), tmp_path / "figs" / "gait.png")
    assert path.stat().st_size > 10_000
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_figure_bad_input_names_the_value(robot):
    from pinhop.viz.figures import FigureError, plot_angles, plot_frames

    with pytest.raises(FigureError, match=re.escape("q.shape=(3, 2)")):
        plot_frames(robot, np.zeros((3, 2)))
    with pytest.raises(FigureError, match=re.escape("t.shape=(2,)")):
        plot_angles(np.zeros(2), np.zeros((3, 4)))
    with pytest.raises(FigureError, match=re.escape("len(phase)=1")):
        plot_angles(np.zeros(3), np.zeros((3, 4)), phase=["stance"])
    with pytest.raises(FigureError, match=re.escape("count=0")):
        plot_frames(robot, np.zeros((3, 4)), count=0)


@pytest.fixture(scope="module")
def simulated(robot):
    """A real hybrid run: thrown into flight, touchdown, stance until link 2 hits the ground."""
    from pinhop.sim.simulate import simulate

    class ElbowPD:
        def torque(self, t, q, v, phase):
            return -30.0 * (q[3] - 0.4) - 5.0 * v[3]

    q0 = np.array([0.0, 0.3, math.radians(80.0), 0.4])
    return simulate(robot, ElbowPD(), q0, np.array([0.5, 1.0, 0.0, 0.0]), 2.0, phase="flight")


def test_html_of_a_simulated_trajectory(robot, simulated, tmp_path):
    (touchdown,) = simulated.events_of("touchdown")
    path = write_trajectory_html(robot, simulated, tmp_path / "sim.html")  # 30 fps
    values = tracks(html_commands(path.read_text()))
    stance = np.array(values[("/meshcat/pinhop/phase/1", ".visible")])  # flight came first
    times = np.arange(stance.size) / 30.0
    assert stance.size == math.floor(simulated.t_end * 30.0) + 1
    np.testing.assert_array_equal(stance, times >= touchdown.t)
    np.testing.assert_array_equal(values[("/meshcat/pinhop/force", ".visible")], stance)
    foot = np.array(values[("/meshcat/pinhop/robot/visuals/link1_1", ".position")])
    q_frames, _ = simulated.sample(times)
    np.testing.assert_allclose(foot[:, [0, 2]], q_frames[:, :2], atol=2e-4)  # linear interp.


def test_play_live_a_simulated_trajectory(robot, simulated, capsys):
    from pinhop.viz import play_live

    before = set(_meshcat_servers())
    play_live(robot, simulated, speed=20.0)
    assert "http://127.0.0.1:" in capsys.readouterr().out
    assert set(_meshcat_servers()) <= before, "play_live left its meshcat server running"


_LIVE_SCRIPT = """
import numpy as np
from pinhop import load_acrobot
from pinhop.sim.simulate import simulate
from pinhop.viz import play_live

class Passive:
    def torque(self, t, q, v, phase):
        return 0.0

robot = load_acrobot()
traj = simulate(robot, Passive(), np.array([0.0, 0.3, 1.3, 1.0]), np.zeros(4), 0.5, "flight")
play_live(robot, traj, repeat=None)  # as ``pinhop hop --viewer``: until interrupted
"""


@pytest.mark.parametrize("name", ["SIGTERM", "SIGHUP"])
def test_live_viewer_server_dies_with_its_parent_on_termination(name):
    """``kill`` or a closed terminal ends the viewer's process and its meshcat server (which
    runs in its own session: the default action would leave it serving its port)."""
    import signal
    import socket
    import subprocess
    import sys
    import time

    process = subprocess.Popen(
        [sys.executable, "-c", _LIVE_SCRIPT], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    server = None
    try:
        url = b""
        deadline = time.monotonic() + 60.0
        while b"http://" not in url and time.monotonic() < deadline:
            url = process.stdout.readline()
            if not url and process.poll() is not None:
                pytest.skip(f"the live viewer did not start: {process.stderr.read()[-500:]!r}")
        if b"http://" not in url:
            pytest.skip("the live viewer printed no URL within 60 s")
        port = int(re.search(rb"http://127\.0\.0\.1:(\d+)", url).group(1))
        [server] = _meshcat_servers(process.pid)
        with socket.create_connection(("127.0.0.1", port), timeout=5.0):
            pass  # serving
        time.sleep(0.5)  # inside the playback loop
        process.send_signal(getattr(signal, name))
        code = process.wait(timeout=30.0)
        survived = os.path.exists(f"/proc/{server}")
    finally:
        if process.poll() is None:
            process.kill()
        if server is not None and os.path.exists(f"/proc/{server}"):
            os.kill(server, signal.SIGKILL)  # the test's own orphan, should it fail
    assert code == 128 + getattr(signal, name), process.stderr.read()[-500:]
    assert not survived, "the meshcat server outlived its parent"
    with pytest.raises(ConnectionRefusedError):
        socket.create_connection(("127.0.0.1", port), timeout=5.0)


def _meshcat_servers(parent_pid: int | None = None) -> list[int]:
    """Process ids of running meshcat servers started by this test process (or another)."""
    parent_pid = os.getpid() if parent_pid is None else parent_pid
    children = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/cmdline", "rb") as f:
                    command = f.read()
                with open(f"/proc/{entry}/stat") as f:
                    parent = int(f.read().rsplit(")", 1)[1].split()[1])
            except OSError:
                continue
            if b"meshcat.servers.zmqserver" in command and parent == parent_pid:
                children.append(int(entry))
    return children
