"""The sampled-data gait against its continuous-time reference (issue 12's accuracy test).

The nominal gait at the 1 kHz control rate (the session's run, ``gait_result``) beside the
continuous-time run of the same plan and controller (``rate=None``: the controller inside
DOP853's right-hand side, rtol = atol = 1e-10), over the first ``CYCLES`` cycles: the same
events, each within 2 ms; every cycle's lift-off direction within 0.2 deg and its angular
momentum within 1 %, its touchdown posture within 0.2 deg; and at every tick of the 1 kHz
run in stance lam_z >= lam_min and |lam_x| <= mu lam_z (the gait's physical checks).
The continuous run is the cost: about 1 min a cycle here (58 s for one in
``benchmarks/gait.py`` on a shared core, where MuJoCo's passive RK4 took 33 us a step), so
the suite runs one cycle (phase B, the release, the flight, the touchdown, phase A and the
rest: every event and mode); two cycles, measured once, agreed as closely (event times within
0.12 ms, lift-off 0.001 deg, L 0.05 %, touchdown 0.08 deg in both cycles).
"""

from __future__ import annotations

import numpy as np
import pytest

from pinhop.gait import run_gait
from pinhop.world import World

CYCLES = 1
RATE = 1000.0


@pytest.fixture(scope="module")
def continuous(gait_robot, gait_plan):
    return run_gait(gait_robot, gait_plan, CYCLES, world=World(mu=1.0), rate=None)


def _events(result, t_end):
    return [e for e in result.trajectory.events if e.t <= t_end + 1e-12]


def test_same_events_within_two_milliseconds(gait_result, continuous):
    assert continuous.ended == "cycles" and len(continuous.cycles) == CYCLES
    t_end = gait_result.cycles[CYCLES - 1].t_end
    sampled, reference = _events(gait_result, t_end), _events(continuous, t_end)
    assert [e.kind for e in sampled] == [e.kind for e in reference]
    assert [e.kind for e in reference] == ["liftoff", "touchdown"] * CYCLES
    errors = [abs(a.t - b.t) for a, b in zip(sampled, reference, strict=True)]
    print(f"\nevent time differences [ms]: {np.round(np.array(errors) * 1e3, 4).tolist()}")
    assert max(errors) <= 2e-3


def test_each_cycle_lifts_off_and_lands_as_the_continuous_run(gait_result, continuous):
    for fast, slow in zip(gait_result.cycles[:CYCLES], continuous.cycles, strict=True):
        direction = fast.liftoff_direction - slow.liftoff_direction
        momentum = (fast.liftoff_momentum - slow.liftoff_momentum) / abs(slow.liftoff_momentum)
        posture = np.subtract(fast.touchdown_posture, slow.touchdown_posture)
        print(
            f"\ncycle {fast.index}: lift-off direction {direction:+.4f} deg, L "
            f"{100 * momentum:+.4f} %, touchdown posture {np.round(posture, 4).tolist()} deg"
        )
        assert abs(direction) <= 0.2
        assert abs(momentum) <= 0.01
        assert np.abs(posture).max() <= 0.2


def test_contact_holds_at_every_tick(gait_result, continuous):
    """lam_z >= lam_min and the mu = 1 cone at every 1 kHz tick in stance but the release
    ticks (their torque step lifts the foot off: the pinned contact would pull), and over both
    runs' cycles (their 1 ms samples and events)."""
    lam_min = gait_result.plan_report["lambda_min"]
    traj = gait_result.trajectory
    t_end = gait_result.cycles[CYCLES - 1].t_end
    released = np.isin(traj.t, [e.t for e in traj.events_of("liftoff")])
    tick = np.abs(traj.t * RATE - np.round(traj.t * RATE)) < 1e-6
    stance = (traj.phase == "stance") & (traj.t <= t_end) & tick & ~released
    lam = traj.lam[stance]
    assert stance.sum() >= 0.7 * t_end * RATE  # most of a cycle is stance
    assert lam[:, 1].min() >= lam_min - 1e-9, lam[:, 1].min()
    assert np.all(np.abs(lam[:, 0]) <= lam[:, 1]), np.max(np.abs(lam[:, 0]) / lam[:, 1])
    for cycle in [*gait_result.cycles[:CYCLES], *continuous.cycles]:
        assert cycle.lambda_z_min >= lam_min - 1e-9, cycle
        assert cycle.friction_ratio_max <= 1.0, cycle
