"""The cycle planner (pinhop.plan): the nominal plan checked by independent physics
(Pinocchio's lam, impact and release at the plan's states), command errors, save/load and the
cache, and the diagnosis of an infeasible command."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from pinhop import AcrobotParams, load_acrobot
from pinhop.contact.laws import foot_drift, foot_jacobian, touchdown_impact
from pinhop.contact.pinned import PinnedStance
from pinhop.errors import PlanningError
from pinhop.plan import (
    TOLERANCES,
    GaitCommand,
    GaitPlan,
    InfeasibleCommandError,
    PlanSettings,
    check_plan,
    plan_gait,
    solve,
)
from pinhop.plan.diagnose import cycle_time_bounds
from pinhop.plan.solve import solve_cycle
from pinhop.plan.starts import guess_from, nearest_seeds, shipped_seeds


def test_plan_meets_the_command(gait_robot, gait_plan):
    report = gait_plan.report()
    assert report["advance"] == pytest.approx(1.0, abs=1e-8)
    assert report["cycle_time"] == pytest.approx(1.0 / 0.3, abs=1e-8)
    assert report["flight_time"] >= 0.32 - 1e-8
    assert report["peak_torque"] <= 0.8 * gait_robot.torque_limit + 1e-6


def test_rest_is_an_equilibrium(gait_robot, gait_plan):
    """x_eq: the CoM above the foot (G1 = 0) and tau_hold = G2, from Pinocchio."""
    q = np.array([0.0, 0.0, *gait_plan.theta_eq])
    gravity = gait_robot.gravity(q)
    assert abs(gravity[2]) < 1e-6 and gait_plan.tau_hold == pytest.approx(gravity[3], abs=1e-6)
    for name, end in (("B", 0), ("A", -1)):
        x = gait_plan.knots[name][:, end]
        assert np.abs(x - [*gait_plan.theta_eq, 0.0, 0.0]).max() < 1e-8


def test_release_and_impact_from_pinocchio(gait_robot, gait_plan):
    """At the release the pinned contact under the flight's first torque would pull and the
    free foot rises; the touchdown impulse lies in the planning cone (0.8 mu)."""
    q, v = gait_plan.liftoff_state()
    tau = float(gait_plan.torques["F"][0])
    assert PinnedStance(gait_robot).dynamics(q, v, tau).lam[1] <= -0.1 + 1e-6
    a = gait_robot.flight_acceleration(q, v, tau)
    foot = foot_jacobian(gait_robot, q) @ a + foot_drift(gait_robot, q, v)
    assert foot[1] >= 1.0 - 1e-6
    q_td, v_td = gait_plan.touchdown_state()
    assert abs(q_td[1]) < 1e-8 and q_td[0] == pytest.approx(1.0, abs=1e-8)
    impact = touchdown_impact(gait_robot, q_td, v_td)
    assert impact.impulse[1] > 0 and abs(impact.impulse[0]) <= 0.8 * impact.impulse[1] + 1e-6


def test_constraints_between_knots(gait_robot, gait_plan):
    """On the interpolant at 64 points per interval (twice the planner's density; Pinocchio's
    lam under the interpolated torque): every constraint group within its tolerance
    (issue 25), and no lower than the margins the planner recorded at its own density by more
    than a tenth of the tolerance."""
    dense = check_plan(gait_plan, 64)
    assert dense.violations() == [], dense
    recorded = gait_plan.margins
    assert recorded is not None and recorded.violations() == []
    for group, tolerance in TOLERANCES.items():
        assert getattr(dense, group) >= getattr(recorded, group) - 0.1 * tolerance, group


def test_save_load_and_cache(gait_robot, gait_plan, gait_cache, tmp_path):
    path = gait_plan.save(tmp_path / "plan.json")
    loaded = GaitPlan.load(path)
    assert loaded.command == gait_plan.command
    assert np.array_equal(loaded.knots["B"], gait_plan.knots["B"])
    assert loaded.report() == gait_plan.report()
    cached = plan_gait(gait_robot, GaitCommand(), cache_dir=gait_cache)
    assert cached.cost == gait_plan.cost


def test_a_plan_holds_its_robot(gait_robot, gait_plan, tmp_path):
    """The saved plan carries its robot's parameters and URDF hash; loading it for another
    robot says so; a copy for another robot answers with that robot's dynamics, not the
    first one's cached rates."""
    heavier = load_acrobot(params=AcrobotParams(m2=1.5))
    path = gait_plan.save(tmp_path / "plan.json")
    saved = json.loads(path.read_text())
    assert saved["urdf_sha"] == gait_robot.urdf_sha and saved["robot"]["m2"] == 1.0
    assert GaitPlan.load(path, gait_robot).robot is gait_robot
    with pytest.raises(PlanningError, match=f"URDF hash '{gait_robot.urdf_sha}'.*m2"):
        GaitPlan.load(path, heavier)
    t = 0.37 * gait_plan.durations["A"]
    own = gait_plan.state("A", t)
    other = replace(gait_plan, robot=heavier).state("A", t)
    assert np.abs(other - own).max() > 1e-4
    assert np.array_equal(gait_plan.state("A", t), own)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"step": 0.0, "speed": 0.3}, "speed=0.3"),
        ({"step": 1.0, "speed": -0.3}, "speed=-0.3"),
        ({"mu": 0.0}, "mu=0.0"),
        ({"torque_budget": 1.5}, "torque_budget=1.5"),
        ({"objective": "fast"}, "objective='fast'"),
        ({"phi_d": math.radians(200.0)}, "phi_d="),
    ],
)
def test_bad_commands(kwargs, match):
    with pytest.raises(PlanningError, match=match):
        GaitCommand(**kwargs)


def test_interval_fractions_grade_the_fast_ends():
    """Widths sum to the phase; the last of phase B and both ends of phase A are 1/ramp of
    the middle ones; the flight and a ramp of 1 are uniform."""
    settings = PlanSettings(mesh_ramp=4)
    for name in ("B", "F", "A"):
        widths = settings.interval_fractions(name)
        assert widths.size == settings.intervals[name]
        assert widths.sum() == pytest.approx(1.0, abs=1e-12)
    b, f, a = (settings.interval_fractions(name) for name in ("B", "F", "A"))
    middle = b[0]
    assert b[-1] == pytest.approx(middle / 4) and b[-4] == pytest.approx(middle)
    assert a[0] == pytest.approx(a[-1]) == pytest.approx(a[10] / 4)
    assert np.allclose(f, f[0])
    assert np.allclose(PlanSettings(mesh_ramp=1).interval_fractions("A"), 1 / 30)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"mesh_ramp": 0}, "mesh_ramp=0"),
        ({"mesh_ramp": 31}, "mesh_ramp=31"),
        ({"normal_force_margin": -1.0}, "normal_force_margin=-1.0"),
    ],
)
def test_bad_settings(kwargs, match):
    with pytest.raises(PlanningError, match=match):
        PlanSettings(**kwargs)


def test_shipped_seeds_are_solved_cycles_of_the_current_planner(gait_robot):
    """Each seed was planned with today's settings and URDF and meets its own command; the
    seeds are distinct commands."""
    seeds = shipped_seeds()
    assert len({seed.command for seed in seeds}) == len(seeds) >= 5
    for seed in seeds:
        assert seed.settings == PlanSettings(), seed.command
        assert seed.robot.urdf_sha == gait_robot.urdf_sha, seed.command
        report = seed.report()
        assert report["advance"] == pytest.approx(seed.command.step, abs=1e-7)
        if seed.command.speed is not None:
            assert report["cycle_time"] == pytest.approx(seed.command.cycle_time, abs=1e-7)


def test_nearest_seed_of_a_backward_step_is_the_mirrored_cycle(gait_robot):
    """The robot is symmetric under x -> -x: the nominal seed's mirror image is a cycle of the
    backward command (Pinocchio's report: -1 m per cycle, the same flight, the impulse
    mirrored) and is the nearest start for it."""
    backward = GaitCommand(step=-1.0, speed=-0.3)
    [start] = nearest_seeds(backward, 1)
    [nominal] = [s for s in shipped_seeds() if s.command == GaitCommand()]
    assert start.command == backward
    assert np.allclose(start.theta_eq, [math.pi - nominal.theta_eq[0], -nominal.theta_eq[1]])
    mirror, original = start.report(), nominal.report()
    assert mirror["advance"] == pytest.approx(-1.0, abs=1e-7)
    assert mirror["flight_time"] == original["flight_time"]
    assert np.allclose(mirror["impulse"], [-original["impulse"][0], original["impulse"][1]])
    assert mirror["liftoff_momentum"] == pytest.approx(-original["liftoff_momentum"])


def test_a_solve_stops_at_its_iteration_cap(gait_robot, gait_plan):
    """The cap holds per solve (IPOPT's own max_iter is fixed when the solver is built)."""
    settings = PlanSettings()
    command = GaitCommand(step=1.2, speed=0.3)
    guess = guess_from(gait_plan, settings)
    _, capped = solve_cycle(gait_robot, command, settings, guess, max_iterations=3)
    assert (capped.status, capped.iterations, capped.success) == (
        "Maximum_Iterations_Exceeded",
        3,
        False,
    )
    _, solved = solve_cycle(gait_robot, command, settings, guess)
    assert solved.success and solved.iterations > 3


def test_cycle_time_outside_the_duration_bounds_fails_without_a_solve(gait_robot, monkeypatch):
    """100 m/s: a 1 m step would last 0.01 s, and the phases last at least 0.97 s, so no
    step up to 10 m plans at that speed; said at once, with no NLP solved."""

    def no_solve(*args, **kwargs):
        raise AssertionError("an NLP was solved")

    monkeypatch.setattr(solve, "solve_cycle", no_solve)
    shortest, _ = cycle_time_bounds(PlanSettings())
    assert shortest == pytest.approx(0.15 + 0.32 + 0.3 + 0.2)
    with pytest.raises(InfeasibleCommandError) as info:
        plan_gait(gait_robot, GaitCommand(step=1.0, speed=100.0))
    assert info.value.binding == ["duration"] and info.value.largest_step is None
    assert "binding: duration; no step plans at 100.0 m/s" in str(info.value)


# largest_step(robot, GaitCommand(step=2.6, speed=0.5), PlanSettings()) on this planner
# (resolution 0.01 m): 2.6625 m at 0.5 m/s on mu = 1, every trial refined until it passes its
# dense check (issue 25; 2.7875 m with the constraints at the knots only, the issue-10 note)
LARGEST_STEP, LARGEST_STEP_SPEED = 2.6625, 0.5


def test_largest_step_bounds_what_plans(gait_robot):
    """0.95 x the largest step found at 0.5 m/s plans (to the command); 1.05 x fails with a
    short error, and 1.10 x names what binds (at 1.05 x, 2.80 m, the elastic solve does not
    converge, as it did not on the planner before the dense check: the diagnosis' own limit)."""
    below = GaitCommand(step=0.95 * LARGEST_STEP, speed=LARGEST_STEP_SPEED)
    report = plan_gait(gait_robot, below).report()
    assert report["advance"] == pytest.approx(below.step, abs=1e-7)
    for factor in (1.05, 1.10):
        above = GaitCommand(step=factor * LARGEST_STEP, speed=LARGEST_STEP_SPEED)
        with pytest.raises(InfeasibleCommandError) as info:
            plan_gait(gait_robot, above, diagnose=False)
        assert len(str(info.value).splitlines()) <= 2
    assert info.value.binding, str(info.value)


def test_infeasible_command_names_what_binds(gait_robot):
    command = GaitCommand(step=1.0, speed=0.3, torque_budget=0.02)
    with pytest.raises(InfeasibleCommandError) as info:
        plan_gait(gait_robot, command, diagnose=True)
    message = str(info.value)
    assert "binding:" in message and "torque" in info.value.binding, message
    assert len(message.splitlines()) <= 2
