"""The gait on a plant that is not the model: the controller identifies the plant from its own
motion (phase B's stance after 0.4 s, the whole robot 80 ms into the first flight) and re-plans
on it (issue 11, model error)."""

import numpy as np
import pytest

from pinhop.campaign import survival
from pinhop.gait import run_gait
from pinhop.gait.tuning import IDENTIFY_FLIGHT, IDENTIFY_STANCE
from pinhop.robot.identify import BaseParameters
from pinhop.robot.model import AcrobotParams, load_acrobot
from pinhop.world import World

CYCLES = 3
# a draw of the campaign's model error (seed 6047338176640714248, rounded): m1 -10 %, m2 +7 %,
# c1 +5 %, c2 -1 %, I1 +8 %, I2 +1 %; with the nominal model the foot slips in phase B at 0.69 s
PLANT = AcrobotParams(m1=0.902, m2=1.074, c1=0.524, c2=0.496, I1=0.0901, I2=0.0843)


@pytest.fixture(scope="module")
def identified_run(gait_robot, gait_plan):
    return run_gait(load_acrobot(params=PLANT), gait_plan, CYCLES, World(mu=1.0), gait_robot)


def test_the_identified_robot_is_the_plant(identified_run, gait_robot):
    """All five base parameters (the dynamics' only dependence on the inertial parameters)
    within 1e-4 of the plant's: the fits are exact up to the integrator's tolerance and the
    trapezoid rule on a 1 ms grid (measured 1e-5)."""
    assert identified_run.identified is not None
    identified = BaseParameters.of(identified_run.identified)
    assert identified.difference(BaseParameters.of(PLANT)) < 1e-4
    summary = identified_run.summary()
    assert summary["identified"]["m1"] == identified_run.identified.m1
    assert identified_run.model == gait_robot.params  # the model given stays on record


def test_identification_is_recorded_where_it_happens(identified_run, gait_plan):
    misses = identified_run.cycles[0].misses
    stance = [m for m in misses if m["what"].startswith("identified phase B's stance")]
    flight = [m for m in misses if m["mode"] == "F" and m["what"].startswith("identified")]
    assert len(stance) == 1 and len(flight) == 1, misses
    assert stance[0]["mode"] == "B" and stance[0]["t"] == pytest.approx(IDENTIFY_STANCE, abs=2e-3)
    liftoff = identified_run.cycles[0].t_liftoff
    assert flight[0]["t"] == pytest.approx(liftoff + IDENTIFY_FLIGHT, abs=2e-3)
    assert not [m for c in identified_run.cycles[1:] for m in c.misses], "cycles 1.. on plan"


def test_the_gait_survives_and_tracks_its_new_plan(identified_run, gait_plan):
    """The campaign's survival rule; after the first cycle the gait tracks the identified
    robot's plan as the nominal gait tracks its own (lift-off within 0.05 deg and 0.1 % of L,
    touchdown within 0.1 deg: the nominal gait's are 0.001 deg, 0.05 %, 0.04 deg); every
    stance instant above the identified robot's lam_min and inside the cone."""
    survived, reason, _ = survival(identified_run, CYCLES)
    assert survived, reason
    lam_min = 0.05 * load_acrobot(params=identified_run.identified).weight
    for c in identified_run.cycles:
        assert c.lambda_z_min >= lam_min - 1e-9, c.lambda_z_min
        assert c.friction_ratio_max <= 1.0, c.friction_ratio_max
        assert c.impulse[1] > 0 and abs(c.impulse[0]) <= c.impulse[1], c.impulse
    for c in identified_run.cycles[1:]:
        assert abs(c.liftoff_direction_error) < 0.05, c.liftoff_direction_error
        assert abs(c.momentum_error_relative) < 1e-3, c.momentum_error_relative
        assert max(np.abs(c.touchdown_error)) < 0.1, c.touchdown_error


def test_without_identification_the_same_plant_fails(gait_robot, gait_plan):
    """The control: the nominal model's controllers alone lose the foot in the first cycle."""
    result = run_gait(
        load_acrobot(params=PLANT), gait_plan, 1, World(mu=1.0), gait_robot, identify=False
    )
    assert result.identified is None
    assert result.ended in ("slip", "fall"), result.ended


def test_the_nominal_plant_keeps_its_model(gait_result):
    """Plant = model: both fits agree with the model within IDENTIFY_TOLERANCE, nothing is
    adopted and no identification is recorded."""
    assert gait_result.identified is None
    assert not [m for c in gait_result.cycles for m in c.misses if "identif" in m["what"]]
