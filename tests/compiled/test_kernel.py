"""The compiled step kernel (pinhop.compiled) against the Pinocchio route it replaces.

The sampled simulator's two routes on the same held torques (each a function of time alone):
every state within 1e-10, every event time within 1e-9 s; single steps column by column; the
pinned stance's compiled affine map against the crba/nle route; and the fallbacks: no
compiler, a compiler that fails, a robot the closed form does not describe.
"""

from __future__ import annotations

import ctypes
import math
import tempfile

import numpy as np
import pytest

from pinhop import load_acrobot
from pinhop.compiled import CompiledFunction, check, compile_function, surface_parameters
from pinhop.compiled.check import load_kernel
from pinhop.compiled.expressions import LOG_COLUMNS, WIDTH
from pinhop.contact.pinned import PinnedStance
from pinhop.errors import ModelError, SimulationError, StateError
from pinhop.robot.model import Acrobot, AcrobotParams
from pinhop.sim.sampled import simulate_sampled
from pinhop.world import Ground, World


@pytest.fixture(scope="module")
def robot():
    return load_acrobot()


@pytest.fixture(scope="module")
def compiled(robot):
    k = load_kernel(robot)
    assert k is not None, "a C compiler is on this machine: the kernel must build"
    return k


class PushOff:
    """A torque of time alone: a push-off in stance, a swing in flight."""

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        return -60.0 + 3.0 * math.sin(40.0 * t) if phase == "stance" else 8.0 * math.sin(30.0 * t)


class Sway:
    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        return 3.0 * math.sin(5.0 * t) - 2.0


SCENARIOS = {
    # stance -> lift-off inside a tick (lam_z -> 0) -> flight -> touchdowns, lift-offs at once
    # and at ticks -> fall (the ideal contact)
    "hops": (PushOff, "stance", (0.0, 0.0, math.pi / 2, 0.3), (0.0,) * 4, 0.6,
             World(mu=math.inf)),
    # flight -> touchdown -> stance -> slip at a tick (mu = 1)
    "landing": (Sway, "flight", (0.0, 0.4, 1.9, 0.4), (0.3, 0.5, -0.5, 0.2), 2.0, World()),
    # the same over steps: the foot passes an edge 4 cm down and lands below it, then slips
    "steps": (Sway, "flight", (0.0, 0.4, 1.9, 0.4), (0.3, 0.5, -0.5, 0.2), 2.0,
              World(ground=Ground.steps([(-0.3, 0.02), (0.1, -0.04)]))),
}  # fmt: skip


def _run(robot, name, route, substeps=1):
    make, phase, q0, v0, t_end, world = SCENARIOS[name]
    return simulate_sampled(
        robot, make(), world, np.array(q0), np.array(v0), 0.0, t_end, phase, 1000.0, substeps,
        None, 100, None, (), [], route=route,
    )  # fmt: skip


@pytest.mark.parametrize(("name", "substeps"), [*((name, 1) for name in SCENARIOS), ("hops", 3)])
def test_kernel_route_reproduces_the_pinocchio_route(robot, compiled, name, substeps):
    fast = _run(robot, name, "kernel", substeps)
    reference = _run(robot, name, "pinocchio", substeps)
    kinds = [e.kind for e in reference.events]
    assert [e.kind for e in fast.events] == kinds
    assert {"liftoff", "touchdown"} & set(kinds) and kinds[-1] in ("fall", "slip")
    assert all(type(e.t) is float for e in fast.events)
    times = max(abs(a.t - b.t) for a, b in zip(fast.events, reference.events, strict=True))
    assert fast.t.shape == reference.t.shape
    state = max(np.abs(fast.q - reference.q).max(), np.abs(fast.v - reference.v).max())
    scale = np.abs(reference.lam).max()
    force = np.abs(fast.lam - reference.lam).max() / scale
    print(f"\n{name} ({substeps} steps a tick): {kinds}; event times {times:.1e} s, state "
          f"{state:.1e}, lam {force:.1e}")  # fmt: skip
    assert times < 1e-9 and np.abs(fast.t - reference.t).max() < 1e-9
    assert state < 1e-10
    assert force < 1e-10
    assert np.array_equal(fast.phase, reference.phase)
    assert np.array_equal(fast.tau_saturated, reference.tau_saturated)
    assert np.abs(fast.tau - reference.tau).max() < 1e-12


def test_one_step_row_matches_the_pinocchio_route_column_by_column(robot, compiled):
    """Random states, h = 0 and a 1 ms step, both phases, on steps ground: the state, its
    derivative, lam, their affine maps, the elbow and the tip, then the row at a tick (a new
    torque, the event functions), within 1e-11 of each column group's size (the end state
    within 1e-13)."""
    from pinhop.sim.routes import PinocchioRoute, SampledLog

    log = SampledLog(4)
    route = PinocchioRoute(robot)
    route.log = log
    rows, row_bytes = log.rows, 8 * WIDTH
    world = World(ground=Ground.steps([(-0.5, 0.1), (0.3, -0.2)]), mu=0.7)
    rng = np.random.default_rng(3)
    groups = [(c, LOG_COLUMNS[c]) for c in LOG_COLUMNS if c not in ("Y", "T")]
    ends = [b for _, b in groups[1:]] + [WIDTH]
    for _ in range(50):
        q = np.array([*rng.normal(size=2), *rng.uniform(-math.pi, math.pi, 2)])
        v = rng.normal(scale=3.0, size=4)
        tau, new_tau = rng.normal(scale=20.0, size=2)
        for phase in ("stance", "flight"):
            if phase == "stance":
                v[:2] = 0.0
            # the phase's event surfaces, off them (no hysteresis shift): kind 1 the stance
            # with the cone (a finite mu), 2 the flight
            kind = 1 if phase == "stance" else 2
            parameters = surface_parameters(kind, world.mu, 0.0, world.ground)
            route.bind_phase(parameters)
            p = (ctypes.c_double * len(parameters))(*parameters)
            for h in (0.0, 1e-3):
                rows[:] = 0.0
                rows[0, :8] = [*q, *v]
                step = route.stance_step if phase == "stance" else route.flight_step
                step(log.base, log.base + row_bytes, tau, 0.0)  # the start row (its slope)
                step(log.base + row_bytes, log.base + 2 * row_bytes, tau, h)
                route.tick(0, log.base + 2 * row_bytes, new_tau)
                expected = rows[2]
                got = compiled.row(phase, [*q, *v], tau, h)
                compiled.tick(ctypes.addressof(p), got.ctypes.data, new_tau)
                assert np.abs(got[:8] - expected[:8]).max() < 1e-13
                for (name, start), end in zip(groups, ends, strict=True):
                    scale = max(1.0, np.abs(expected[start:end]).max())
                    error = np.abs(got[start:end] - expected[start:end]).max() / scale
                    assert error < 1e-11, f"{phase}, h={h}: column {name} off by {error:.1e}"


def test_compiled_pinned_stance_matches_the_crba_route(robot, compiled):
    fast, slow = PinnedStance(robot), PinnedStance(robot, compiled=False)
    assert fast.compiled and not slow.compiled
    rng = np.random.default_rng(5)
    for _ in range(200):
        q = np.array([rng.uniform(-2, 2), 0.0, *rng.uniform(-math.pi, math.pi, 2)])
        v = np.array([0.0, 0.0, *rng.uniform(-6, 6, 2)])
        a, b = np.array(fast.affine(q, v)), np.array(slow.affine(q, v))
        for part in (slice(0, 2), slice(2, 4), slice(4, 6), slice(6, 8)):
            error = np.linalg.norm(a[part] - b[part]) / np.linalg.norm(b[part])
            assert error < 1e-12
        assert np.array_equal(fast.mass, slow.mass) and np.array_equal(fast.bias, slow.bias)


def test_no_compiler_falls_back_to_pinocchio(robot, monkeypatch, tmp_path):
    monkeypatch.setattr(check, "LOADED_KERNELS", {})
    monkeypatch.setenv("CC", "no-such-compiler-here")
    monkeypatch.setenv("PINHOP_KERNEL_DIR", str(tmp_path))
    assert load_kernel(robot) is None
    assert not PinnedStance(robot).compiled
    with pytest.raises(SimulationError, match="route='kernel'"):
        _run(robot, "landing", "kernel")
    auto, reference = _run(robot, "landing", "auto"), _run(robot, "landing", "pinocchio")
    assert np.array_equal(auto.q, reference.q) and np.array_equal(auto.t, reference.t)


def test_failing_compiler_falls_back(robot, monkeypatch, tmp_path):
    monkeypatch.setattr(check, "LOADED_KERNELS", {})
    monkeypatch.setenv("CC", "false")  # exits 1, writes nothing
    monkeypatch.setenv("PINHOP_KERNEL_DIR", str(tmp_path / "kernels"))
    monkeypatch.setattr(tempfile, "gettempdir", lambda: str(tmp_path / "tmp"))
    assert load_kernel(robot) is None
    assert not list((tmp_path / "kernels").glob("*.so"))


def test_built_once_per_cache_folder(robot, monkeypatch, tmp_path):
    monkeypatch.setattr(check, "LOADED_KERNELS", {})
    monkeypatch.setenv("PINHOP_KERNEL_DIR", str(tmp_path))
    first = load_kernel(robot)
    assert first is not None and first.path.parent == tmp_path
    stamp = first.path.stat().st_mtime_ns
    monkeypatch.setattr(check, "LOADED_KERNELS", {})
    again = load_kernel(robot)
    assert again is not None and again.path == first.path
    assert again.path.stat().st_mtime_ns == stamp  # loaded, not rebuilt
    assert load_kernel(robot) is again  # once per process


def test_a_robot_the_closed_form_does_not_describe_runs_on_pinocchio(monkeypatch, tmp_path):
    """An elbow 5 cm above link 1's axis: the two-link closed form (elbow on the axis) is not
    this robot, so no kernel, and the pinned stance keeps crba/nle."""
    monkeypatch.setenv("PINHOP_KERNEL_DIR", str(tmp_path))
    urdf = AcrobotParams().to_urdf().replace('<origin xyz="1.0 0 0"', '<origin xyz="1.0 0 0.05"', 1)
    assert '0 0.05"' in urdf
    odd = Acrobot(urdf)
    assert load_kernel(odd) is None
    assert not PinnedStance(odd).compiled


def test_bad_route_raises(robot):
    with pytest.raises(StateError, match="route='fast'"):
        _run(robot, "landing", "fast")


def test_compiled_function_matches_casadi(monkeypatch, tmp_path):
    """A scan (mapaccum) of a nonlinear step compiled to C gives CasADi's own outputs; without
    a compiler the function itself comes back."""
    import casadi as ca

    monkeypatch.setenv("PINHOP_KERNEL_DIR", str(tmp_path))
    x, c = ca.SX.sym("x", 2), ca.SX.sym("c", 3)
    step = ca.Function(
        "step", [x, c], [x + c[2] * ca.vertcat(ca.sin(x[1]), -c[0] * x[0]), c[1] * x]
    )
    scan = step.mapaccum(50)
    fast = compile_function(scan)
    assert isinstance(fast, CompiledFunction)
    start = np.array([[0.3], [-1.2]])
    columns = np.random.default_rng(1).normal(size=(3, 50))
    for got, value in zip(fast(start, columns), scan(start, columns), strict=True):
        expected = np.asarray(value)
        assert got.shape == expected.shape
        assert np.abs(got - expected).max() <= 1e-14 * np.abs(expected).max()
    with pytest.raises(ModelError, match="expected"):
        fast(np.zeros(3), columns)
    monkeypatch.setenv("CC", "no-such-compiler-here")
    assert compile_function(scan) is scan


def test_solve_many_is_solve_at_each_state(robot, compiled):
    """One kernel call at 300 states gives solve()'s values at each (bit for bit: the same C
    and the same float arithmetic); the crba/nle route's to 1e-12; bad shapes raise."""
    fast, slow = PinnedStance(robot), PinnedStance(robot, compiled=False)
    rng = np.random.default_rng(8)
    n = 300
    q = np.column_stack([rng.uniform(-2, 2, n), np.zeros(n), rng.uniform(-3, 3, (n, 2))])
    v = np.column_stack([np.zeros((n, 2)), rng.uniform(-6, 6, (n, 2))])
    tau = rng.uniform(-80, 80, n)
    many = fast.solve_many(q, v, tau)
    one = np.array([fast.solve(a, b, float(t)) for a, b, t in zip(q, v, tau, strict=True)])
    assert np.array_equal(many, one)
    reference = slow.solve_many(q, v, tau)
    assert np.abs(many - reference).max() <= 1e-12 * np.abs(reference).max()
    with pytest.raises(StateError, match=r"expected \(n, 4\)"):
        fast.solve_many(q[:, :3], v, tau)
