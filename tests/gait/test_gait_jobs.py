"""The controller's slow jobs on the simulated clock (pinhop.gait.jobs, issue 26): a re-plan's
result acts from its delivery tick on, never before; one whose phase ends before it is
cancelled; a trigger while one runs is skipped; a failed job leaves the fast loop running;
a job over its budget in wall mode is a miss; a model-error trial survives with the budgets."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from pinhop.campaign.trials import replay, survival
from pinhop.errors import PlanningError
from pinhop.gait import GaitController
from pinhop.gait.jobs import BUDGETS, Jobs, Latency
from pinhop.gait.tuning import REPLAN_THRESHOLD
from pinhop.sim.trajectory import Event

DT = 1e-3
LATENCY = 0.05  # [s] the phase A re-plan's budget in these tests


def _touchdown_off_plan(controller, plan, offset=3.0):
    """An off-plan touchdown (``offset`` threshold units from phase A's start): (t, q, v)."""
    controller.start_cycle(0.0)
    start = controller.trackers["A"].x_ref[0]
    x = start + offset * np.array([*[REPLAN_THRESHOLD[0]] * 2, *[REPLAN_THRESHOLD[1]] * 2])
    q = np.array([plan.command.step, 0.0, x[0], x[1]])
    v = np.array([0.0, 0.0, x[2], x[3]])
    t = 1.2345  # off the tick grid, as an event is
    controller.on_event(Event("touchdown", t, q, np.zeros(4), {"v_plus": v}))
    return t, q, v


def _budget(**budgets: float) -> Latency:
    return Latency("budget", budgets={**BUDGETS, **budgets})


def test_a_replan_acts_from_its_delivery_tick_on(gait_robot, gait_plan):
    """Phase A re-planned at an off-plan touchdown with a 50 ms budget: the torques track the
    nominal phase A through the QP up to the tick before t_touchdown + 50 ms, and the re-plan
    (anchored at the touchdown, starting at the measured state) from that tick on."""
    controller = GaitController(gait_robot, gait_plan, latency=_budget(phase_a_replan=LATENCY))
    nominal = controller.trackers["A"]
    t, q, v = _touchdown_off_plan(controller, gait_plan)
    [job] = controller.jobs.records
    assert job.kind == "phase_a_replan" and job.latency == LATENCY
    assert job.t_delivered == pytest.approx(DT * math.ceil((t + LATENCY) / DT), abs=1e-12)
    x = np.array([q[2], q[3], v[2], v[3]])
    ticks = DT * np.arange(math.ceil(t / DT), round(job.t_delivered / DT) + 3)
    for tick in ticks:
        tau = controller.torque(tick, q, v, "stance")
        tracker = controller.trackers["A"]
        if tick < job.t_delivered - 1e-12:
            assert tracker is nominal and job.outcome == "pending"
        else:
            assert tracker is not nominal and job.outcome == "applied"
            assert np.allclose(tracker.x_ref[0], x, atol=1e-9)
        expected = controller.qp.nearest_torque(q.tolist(), v.tolist(), tracker.torque(tick - t, x))
        assert tau == pytest.approx(expected, abs=1e-9)
    assert not controller.misses


def test_a_job_whose_phase_ends_first_is_cancelled(gait_robot, gait_plan):
    """A phase A re-plan due after phase A has ended (its budget longer than phase A) is
    cancelled when the rest begins: recorded so, and a miss; the rest goes on."""
    budget = gait_plan.durations["A"] + 0.2
    controller = GaitController(gait_robot, gait_plan, latency=_budget(phase_a_replan=budget))
    t, q, v = _touchdown_off_plan(controller, gait_plan)
    [job] = controller.jobs.records
    for tick in DT * np.arange(math.ceil(t / DT), math.ceil(job.t_delivered / DT) + 1):
        assert math.isfinite(controller.torque(tick, q, v, "stance"))  # a held state
    assert controller.mode == "rest" and job.outcome == "cancelled"
    assert controller.jobs.next_delivery == math.inf
    [cancelled] = [m for m in controller.misses if "cancelled" in m.what]
    assert cancelled.what == "phase_a_replan cancelled: its A ended before its delivery"
    assert cancelled.t == pytest.approx(t + gait_plan.durations["A"], abs=DT)


def test_a_trigger_while_its_kind_runs_is_skipped(gait_robot, gait_plan):
    """A push in phase A while the touchdown's re-plan runs: the push's re-plan is skipped
    (recorded), the running one kept and applied."""
    controller = GaitController(gait_robot, gait_plan, latency=_budget(phase_a_replan=LATENCY))
    t, q, v = _touchdown_off_plan(controller, gait_plan)
    push = Event("push", t + 0.01, q, v, {"v_plus": v + 0.5, "released": False})
    controller.on_event(push)
    assert [j.outcome for j in controller.jobs.records] == ["pending", "skipped"]
    controller.torque(controller.jobs.records[0].t_delivered, q, v, "stance")
    assert [j.outcome for j in controller.jobs.records] == ["applied", "skipped"]


def test_a_failed_job_leaves_the_fast_loop_running(gait_robot, gait_plan, monkeypatch):
    """A re-plan that raises is a failed job and a miss; the ticks go on along the nominal
    phase A."""
    controller = GaitController(gait_robot, gait_plan, latency=_budget(phase_a_replan=LATENCY))
    nominal = controller.trackers["A"]

    def broken(*args, **kwargs):
        raise PlanningError("a re-plan that breaks")

    monkeypatch.setattr(controller.replanning, "phase_a", broken)
    t, q, v = _touchdown_off_plan(controller, gait_plan)
    [job] = controller.jobs.records
    for tick in DT * np.arange(math.ceil(t / DT), math.ceil(t / DT) + 100):
        assert math.isfinite(controller.torque(tick, q, v, "stance"))
        assert (job.outcome == "failed") == (tick >= job.t_delivered - 1e-12)
    assert [m.what for m in controller.misses] == ["phase_a_replan failed: a re-plan that breaks"]
    assert controller.misses[0].t == job.t_delivered
    assert controller.trackers["A"] is nominal


def test_a_job_over_its_budget_in_wall_mode_is_a_miss():
    """Wall mode: a job slowed to 20 ms against a 5 ms budget is charged its wall time (times
    the factor), delivered at the first tick after it, applied, and recorded as an overrun
    and a miss."""
    misses: list[tuple[float, str]] = []
    latency = Latency("wall", factor=2.0, budgets={**BUDGETS, "phase_b_replan": 0.005})
    jobs = Jobs(latency, DT, lambda t, what: misses.append((t, what)))
    applied: list[float] = []

    def slow() -> str:
        time.sleep(0.02)
        return "plan"

    state = np.zeros(4), np.zeros(4)

    def apply(result: str, now: tuple) -> bool:
        applied.append(now[0])
        return True

    jobs.start("phase_b_replan", (0.1, *state), "B", slow, apply)
    [job] = jobs.records
    assert job.wall >= 0.02 and job.latency == pytest.approx(2.0 * job.wall)
    assert job.t_delivered == pytest.approx(DT * math.ceil((0.1 + job.latency) / DT), abs=1e-12)
    jobs.deliver((job.t_delivered - DT, *state))
    assert not applied and job.outcome == "pending"
    jobs.deliver((job.t_delivered, *state))
    assert applied == [job.t_delivered] and job.outcome == "overrun"
    assert misses and misses[0][1].startswith("phase_b_replan took")


def test_a_model_error_trial_survives_with_the_budgets(gait_plan):
    """One model-error trial of the campaign (the dump script's seed), 2 cycles, every job on
    its budget latency (:data:`BUDGETS`): it survives, every job charged its budget. With
    today's budgets (seconds) each result comes after the phase it serves and is cancelled:
    the trial survives on the model's own plan, its touchdowns 1.7 deg off and |lam_x|/lam_z
    at the stance QP's 0.95 mu (with latency none: 0.14 deg and 0.79)."""
    _, result = replay("model", 3, 2, gait_plan, latency=Latency("budget"))
    charged = [j for j in result.jobs if j.outcome != "skipped"]
    assert charged and all(j.latency == BUDGETS[j.kind] for j in charged)
    ok, reason, _ = survival(result, 2)
    assert ok, reason


@pytest.mark.parametrize(
    ("arguments", "name"),
    [
        ({"mode": "fast"}, "mode"),
        ({"factor": 0.0}, "factor"),
        ({"budgets": {"flight_replan": 1.0}}, "budgets"),
    ],
)
def test_a_bad_latency_is_refused_by_name(arguments, name):
    """A latency mode, compute factor or budget table out of range: PlanningError naming it."""
    with pytest.raises(PlanningError) as error:
        Latency(**arguments)
    assert error.value.name == name
