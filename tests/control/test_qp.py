"""The stance QP against physics and against the closed-form clip (issue 5, deliverable 1)."""

from __future__ import annotations

import math

import numpy as np
import proxsuite
import pytest

from pinhop import load_acrobot
from pinhop.compiled.check import load_kernel
from pinhop.contact.laws import stance_dynamics
from pinhop.control.qp.solver import BOUND_NAMES, StanceQP
from pinhop.errors import InfeasibleError, PinhopError, StateError

THETA2_ROW = np.array([0.0, 0.0, 0.0, 1.0])
# (lambda_min [N], mu, torque_limit [N m]) of the workspaces the random states cycle through
CONFIGS = ((0.4, 1.0, 20.0), (2.0, 0.5, 6.0), (5.0, 0.8, 3.0), (8.0, 3.0, 20.0), (12.0, 5.0, 40.0))


@pytest.fixture(scope="module")
def robot():
    return load_acrobot()


def _random_state(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    q = np.array([0.0, 0.0, rng.uniform(0.3, math.pi - 0.3), rng.uniform(-2.8, 2.8)])
    v = np.array([0.0, 0.0, *rng.uniform(-2.5, 2.5, size=2)])
    return q, v


def _random_task(rng: np.random.Generator) -> tuple[np.ndarray, float, float]:
    """An output row (theta2, or a random combination of the angles), its drift, a target."""
    row = THETA2_ROW if rng.uniform() < 0.5 else np.array([0.0, 0.0, *rng.normal(size=2)])
    return row, float(rng.normal()), float(rng.uniform(-150.0, 150.0))


def _oracle(robot, q, v, row, drift, desired, lambda_min, mu, tau_max, eps):
    """Independent closed form: the affine maps from stance_dynamics, the interval, the clip."""
    s0 = stance_dynamics(robot, q, v, 0.0)
    s1 = stance_dynamics(robot, q, v, 1.0)
    a0, a1 = s0.a, s1.a - s0.a
    l0, l1 = s0.lam, s1.lam - s0.lam
    # reduced objective 1/2 (alpha + beta tau)^2 + eps/2 |z(tau)|^2, z = (a, tau, lam)
    alpha, beta = row @ a0 + drift - desired, row @ a1
    z0 = np.concatenate([a0, [0.0], l0])
    z1 = np.concatenate([a1, [1.0], l1])
    tau_free = -(beta * alpha + eps * z0 @ z1) / (beta**2 + eps * z1 @ z1)
    low, high = -tau_max, tau_max
    # each constraint c0 + c1 tau >= 0
    for c0, c1 in (
        (l0[1] - lambda_min, l1[1]),
        (mu * l0[1] - l0[0], mu * l1[1] - l1[0]),
        (mu * l0[1] + l0[0], mu * l1[1] + l1[0]),
    ):
        if c1 > 0:
            low = max(low, -c0 / c1)
        elif c1 < 0:
            high = min(high, -c0 / c1)
        elif c0 < 0:
            return None, (math.inf, -math.inf)
    if low > high:
        return None, (low, high)
    return float(np.clip(tau_free, low, high)), (low, high)


@pytest.fixture(scope="module")
def random_cases(robot):
    """200 feasible seeded states solved by the QP, with the oracle's answer."""
    rng = np.random.default_rng(5)
    workspaces = [StanceQP(robot, lambda_min=c[0], mu=c[1], torque_limit=c[2]) for c in CONFIGS]
    cases = []
    while len(cases) < 200:
        q, v = _random_state(rng)
        row, drift, desired = _random_task(rng)
        index = len(cases) % len(CONFIGS)
        lambda_min, mu, tau_max = CONFIGS[index]
        workspace = workspaces[index]
        expected, interval = _oracle(
            robot, q, v, row, drift, desired, lambda_min, mu, tau_max, workspace.regularization
        )
        if expected is None:
            continue
        sol = workspace.solve(q, v, row, drift, desired)
        cases.append((q, v, row, drift, desired, CONFIGS[index], sol, expected, interval))
    return cases


def test_solution_meets_every_constraint(robot, random_cases):
    for q, v, _, _, _, (lambda_min, mu, tau_max), sol, _, _ in random_cases:
        physics = stance_dynamics(robot, q, v, sol.tau)  # Pinocchio's own constrained dynamics
        assert np.max(np.abs(physics.a - sol.vdot)) < 1e-9
        assert np.max(np.abs(physics.lam - sol.lam)) < 1e-9
        assert np.max(np.abs(sol.vdot[:2])) < 1e-9  # the foot does not accelerate
        lam_x, lam_z = sol.lam
        assert lam_z >= lambda_min - 1e-9
        assert abs(lam_x) <= mu * lam_z + 1e-9
        assert abs(sol.tau) <= tau_max + 1e-9


def test_matches_closed_form_clip(random_cases):
    counts = dict.fromkeys(BOUND_NAMES, 0)
    for *_, sol, expected, interval in random_cases:
        assert sol.tau == pytest.approx(expected, abs=1e-6)
        assert (sol.interval.low, sol.interval.high) == pytest.approx(interval, abs=1e-9)
        for name in sol.active:
            counts[name] += 1
    friction = counts["friction_forward"] + counts["friction_backward"]
    assert counts["lambda_min"] >= 30, counts
    assert friction >= 30, counts
    assert counts["torque_limit"] >= 30, counts


def test_active_bounds_are_reported_where_the_clip_binds(random_cases):
    for *_, sol, expected, (low, high) in random_cases:
        at_bound = min(abs(expected - low), abs(expected - high)) < 1e-7
        assert bool(sol.active) == at_bound


def test_closed_form_warm_start_is_the_solvers_optimum(robot):
    """The warm start (closed-form primal and multipliers) against a cold proxsuite solve of the
    same H, g, A, b, C, l, u: proxsuite accepts it as it is (0 iterations) on the seeded states,
    and it is the optimum proxsuite finds from scratch, multipliers included."""
    rng = np.random.default_rng(23)
    workspaces = [StanceQP(robot, lambda_min=c[0], mu=c[1], torque_limit=c[2]) for c in CONFIGS]
    workspaces.append(StanceQP(robot, mu=math.inf))
    solved = 0
    while solved < 60:
        q, v = _random_state(rng)
        row, drift, desired = _random_task(rng)
        qp = workspaces[solved % len(workspaces)]
        try:
            sol = qp.solve(q, v, row, drift, desired)
        except InfeasibleError:
            continue
        assert sol.iterations == 0
        problem = qp.problem
        cold = proxsuite.proxqp.dense.QP(7, 6, problem.inequality.shape[0])
        cold.settings.eps_abs = 1e-12
        cold.settings.eps_rel = 0.0
        cold.init(*problem)
        cold.solve()
        assert cold.results.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
        warm = qp.solver.results
        scale = max(1.0, np.abs(cold.results.x).max())
        np.testing.assert_allclose(warm.x, cold.results.x, rtol=0, atol=1e-8 * scale)
        for name in ("y", "z"):
            expected = getattr(cold.results, name)
            atol = 1e-7 * max(1.0, np.abs(expected).max())
            np.testing.assert_allclose(getattr(warm, name), expected, rtol=0, atol=atol)
        solved += 1


def test_unconstrained_optimum_is_output_zeroing(robot):
    """Inside the interval the QP torque zeroes the output error: theta2_ddot = desired."""
    rng = np.random.default_rng(11)
    qp = StanceQP(robot, mu=1.0)
    checked = 0
    while checked < 50:
        q, v = _random_state(rng)
        desired = rng.uniform(-10.0, 10.0)
        s0 = stance_dynamics(robot, q, v, 0.0)
        s1 = stance_dynamics(robot, q, v, 1.0)
        tau_zeroing = (desired - s0.a[3]) / (s1.a[3] - s0.a[3])  # eq. (11) for h = theta2
        lam = stance_dynamics(robot, q, v, tau_zeroing).lam
        if abs(tau_zeroing) > 19.0 or lam[1] < 1.0 or abs(lam[0]) > 0.9 * lam[1]:
            continue
        sol = qp.solve(q, v, THETA2_ROW, 0.0, desired)
        assert sol.tau == pytest.approx(tau_zeroing, abs=1e-6)
        assert sol.output_acceleration[0] == pytest.approx(desired, abs=1e-6)
        assert sol.active == ()
        checked += 1


def test_empty_interval_raises_with_state_and_bounds(robot):
    """Spinning fast about the foot needs a pull (centripetal force): no torque helps."""
    qp = StanceQP(robot)
    q = np.array([0.0, 0.0, math.pi / 2, 0.0])
    v = np.array([0.0, 0.0, 8.0, 0.0])
    assert stance_dynamics(robot, q, v, 0.0).lam[1] < 0
    with pytest.raises(InfeasibleError, match=r"q=.*v=.*lambda_min=.*mu=.*torque_limit="):
        qp.solve(q, v, THETA2_ROW, 0.0, 0.0)


def test_empty_intervals_raise_on_random_states(robot):
    """Every state the oracle finds infeasible raises; every feasible one solves."""
    rng = np.random.default_rng(3)
    lambda_min, mu, tau_max = 5.0, 0.3, 2.0
    qp = StanceQP(robot, lambda_min=lambda_min, mu=mu, torque_limit=tau_max)
    raised = 0
    for _ in range(100):
        q, v = _random_state(rng)
        expected, _ = _oracle(robot, q, v, THETA2_ROW, 0.0, 0.0, lambda_min, mu, tau_max, 1e-9)
        if expected is None:
            with pytest.raises(InfeasibleError):
                qp.solve(q, v, THETA2_ROW, 0.0, 0.0)
            raised += 1
        else:
            qp.solve(q, v, THETA2_ROW, 0.0, 0.0)
    assert raised >= 10


def test_infinite_friction_drops_the_cone(robot):
    qp = StanceQP(robot, mu=math.inf)
    q = np.array([0.0, 0.0, 1.2, 0.5])
    v = np.array([0.0, 0.0, 1.0, -1.0])
    sol = qp.solve(q, v, THETA2_ROW, 0.0, 40.0)
    assert set(sol.active) <= {"lambda_min", "torque_limit"}


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"lambda_min": -1.0}, "lambda_min=-1.0"),
        ({"mu": 0.0}, "mu=0.0"),
        ({"torque_limit": math.nan}, "torque_limit=nan"),
        ({"eps_abs": 1e-6}, "eps_abs=1e-06"),
        ({"n_outputs": 2, "weights": [1.0]}, "weights="),
    ],
)
def test_bad_settings_raise(robot, kwargs, match):
    with pytest.raises(PinhopError, match=match):
        StanceQP(robot, **kwargs)


def test_bad_task_shape_raises(robot):
    qp = StanceQP(robot, n_outputs=2)
    q = np.array([0.0, 0.0, 1.2, 0.5])
    with pytest.raises(PinhopError, match=r"jacobian.shape=\(1, 4\)"):
        qp.solve(q, np.zeros(4), THETA2_ROW, 0.0, 0.0)


def test_nearest_torque_is_proxsuites_answer(robot):
    """The tick's entry against the general one: on seeded states and desired torques, the
    torque of ``solve`` on the elbow's acceleration that the desired torque gives (Pinocchio's
    constrained dynamics), inside the interval (closed form) and at a bound (proxsuite); the
    same states infeasible for both."""
    rng = np.random.default_rng(31)
    workspaces = [StanceQP(robot, lambda_min=c[0], mu=c[1], torque_limit=c[2]) for c in CONFIGS]
    workspaces.append(StanceQP(robot, mu=math.inf))
    inside = bound = infeasible = 0
    for i in range(400):
        q, v = _random_state(rng)
        desired = float(rng.uniform(-30.0, 30.0))
        qp = workspaces[i % len(workspaces)]
        acceleration = stance_dynamics(robot, q, v, desired).a[3]
        try:
            expected = qp.solve(q, v, THETA2_ROW, 0.0, acceleration)
        except InfeasibleError:
            with pytest.raises(InfeasibleError, match=r"q=.*v=.*lambda_min="):
                qp.nearest_torque(q, v, desired)
            infeasible += 1
            continue
        tau = qp.nearest_torque(q, v, desired)
        assert tau == pytest.approx(expected.tau, abs=1e-9)
        if expected.active:
            bound += 1
        else:
            assert tau == pytest.approx(desired, abs=1e-6)  # eps moves it by ~1e-9 |z|
            inside += 1
    assert inside >= 40 and bound >= 40 and infeasible >= 10, (inside, bound, infeasible)


def test_nearest_torque_compiled_closed_form_is_pythons(robot):
    """The kernel's closed form of the tick (interval, stationary point) against the Python
    route's on the same stance terms, on seeded states: the same torque to the bit where no
    bound binds (the same arithmetic in the same order); elsewhere, and against the Python
    route's own stance terms (Pinocchio's crba/nle), the same torque to rounding and the
    same states infeasible."""
    if load_kernel(robot) is None:
        pytest.skip("no compiled kernel on this machine")
    rng = np.random.default_rng(32)
    pairs = [
        (StanceQP(robot, **settings), StanceQP(robot, compiled=False, **settings))
        for settings in (
            *({"lambda_min": c[0], "mu": c[1], "torque_limit": c[2]} for c in CONFIGS),
            {"mu": math.inf},
        )
    ]
    assert all(fast.compiled_nearest for fast, _ in pairs)
    outcomes = {"inside": 0, "bound": 0, "infeasible": 0}
    for i in range(300):
        q, v = _random_state(rng)
        desired = float(rng.uniform(-30.0, 30.0))
        fast, slow = pairs[i % len(pairs)]
        try:
            expected = slow.nearest_torque(q, v, desired)
        except InfeasibleError:
            with pytest.raises(InfeasibleError):
                fast.nearest_torque(q.tolist(), v.tolist(), desired)
            outcomes["infeasible"] += 1
            continue
        tau = fast.nearest_torque(q.tolist(), v.tolist(), desired)
        assert tau == pytest.approx(expected, rel=1e-12, abs=1e-12)
        free = slow.stationary_torque(fast.stance.affine_of(q.tolist(), v.tolist()), desired)
        if free is None:
            outcomes["bound"] += 1
        else:
            assert tau == free
            outcomes["inside"] += 1
    assert min(outcomes.values()) >= 10, outcomes


def test_nearest_torque_bad_input_raises(robot):
    q, v = np.array([0.0, 0.0, 1.2, 0.5]), np.zeros(4)
    with pytest.raises(PinhopError, match="desired=nan"):
        StanceQP(robot).nearest_torque(q, v, math.nan)
    with pytest.raises(PinhopError, match="n_outputs=2"):
        StanceQP(robot, n_outputs=2).nearest_torque(q, v, 0.0)
    for bad in ([0.0, 0.0, math.inf, 0.5], [0.0, 0.0, 1.2], ["a", 0.0, 1.2, 0.5]):
        with pytest.raises(StateError, match="q"):
            StanceQP(robot).nearest_torque(bad, v, 0.0)
