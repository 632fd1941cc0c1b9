"""How a gait run ends (issue 11): a controller that misses its purpose records the miss and
the run goes on; a physical event ends the run with its log kept and its reason in the summary;
a non-finite state still raises."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from pinhop import load_acrobot
from pinhop.errors import SimulationError
from pinhop.gait import run_gait
from pinhop.push import Push
from pinhop.world import World

WEAK_MOTOR = 5.0  # [N m] the plant's elbow limit; the plan's torque step needs far more


@pytest.fixture(scope="module")
def weak_run(gait_robot, gait_plan):
    """The nominal plan and controllers (80 N m model) on a plant whose elbow gives 5 N m."""
    plant = load_acrobot(params=replace(gait_robot.params, torque_limit=WEAK_MOTOR))
    return run_gait(plant, gait_plan, 2, world=World(mu=1.0), model=gait_robot)


def test_a_release_that_cannot_release_is_a_miss_and_the_run_goes_on(weak_run, gait_plan):
    release = gait_plan.durations["B"]
    [cycle] = weak_run.cycles
    [rejected, miss] = cycle.misses
    # the record holds the torque commanded, the plant applied 5 N m: no robot fits it
    assert rejected["mode"] == "B"
    assert "stance identification: stance fit: residual" in rejected["what"]
    assert miss["mode"] == "release" and miss["what"] == "the torque step did not release the foot"
    assert release + 0.02 - 1e-9 <= miss["t"] < release + 0.03  # after the 20 ms grace
    assert weak_run.trajectory.t_end > miss["t"] + 0.05  # it went on, in stance, still tracking
    assert weak_run.summary()["cycles"][0]["misses"] == [rejected, miss]
    after = weak_run.trajectory.t > miss["t"]
    assert np.all(weak_run.trajectory.phase[after] == "stance")
    assert np.abs(weak_run.trajectory.tau).max() <= WEAK_MOTOR  # the plant's motor, saturated
    assert weak_run.trajectory.tau_saturated.any()


def test_a_fall_ends_the_run_with_its_log_and_reason(weak_run):
    traj = weak_run.trajectory
    fall = traj.events[-1]
    assert [e.kind for e in traj.events] == ["fall"] and fall.info["point"] in ("elbow", "tip")
    assert weak_run.ended == "fall" and weak_run.cycles[0].outcome == "fall"
    assert len(weak_run.cycles) == 1  # the second cycle never started
    assert traj.t[0] == 0.0 and traj.t_end == fall.t and np.all(np.diff(traj.t) >= 0)
    _, elbow, tip = load_acrobot().points(fall.q)  # lengths: the plant's, the model's
    assert min(elbow[1], tip[1]) == pytest.approx(0.0, abs=1e-9)  # a point on the ground
    ended = weak_run.summary()["ended"]
    assert ended["how"] == "fall" and ended["t"] == fall.t
    assert ended["last_event"]["kind"] == "fall" and ended["last_event"]["t"] == fall.t
    assert weak_run.summary()["plant"]["torque_limit"] == WEAK_MOTOR
    assert weak_run.summary()["model"]["torque_limit"] == load_acrobot().torque_limit


def test_a_non_finite_state_still_raises(gait_robot, gait_plan):
    """A push of 1e200 N s in flight overflows the state: not a physical event, an error."""
    d = gait_plan.durations
    push = Push(d["B"] + 0.5 * d["F"], (1e200, 0.0))
    with pytest.raises(SimulationError, match="non-finite"):
        run_gait(gait_robot, gait_plan, 1, world=World(mu=1.0), pushes=[push])
