"""The robustness campaign (issue 11): reproducible draws, a small campaign on a 2-worker
LocalCluster with a negative control (a 5 N s push) that must count as a failure, and a trial
whose simulation raises counted as a failure (a programming error still raises)."""

from __future__ import annotations

import csv
import itertools
import json
import math

import pytest

import pinhop.campaign.trials
from pinhop import load_acrobot
from pinhop.campaign import (
    CSV_COLUMNS,
    campaign_main,
    campaign_specs,
    dask_client,
    replay,
    run_campaign,
    run_trial,
    write_outputs,
)
from pinhop.campaign.disturbances import (
    CATEGORIES,
    MODEL_BOUNDS,
    MU_LOW,
    PUSH_MAX,
    STEP_MAX,
    TrialSpec,
    category_seeds,
    sample_trial,
)
from pinhop.errors import PlanningError, SimulationError
from pinhop.gait import run_gait

TRIALS, CYCLES = 1, 2  # 5 tasks, about 40 s on 2 workers (a cycle costs ~5-15 s wall)
CONTROL = TrialSpec("push", seed=0, cycles=CYCLES, size=5.0, pushes=((0.2, 5.0, 0.0, "B"),))


@pytest.fixture(scope="module")
def plan(gait_plan):
    """The nominal plan (conftest's, planned once per session into ``gait_cache``)."""
    return gait_plan


@pytest.fixture(scope="module")
def client():
    with dask_client(n_workers=2) as client:
        yield client


@pytest.fixture(scope="module")
def campaign(plan, client):
    specs = [*campaign_specs(plan, TRIALS, CYCLES, seed=3), CONTROL]
    return run_campaign(plan, specs, seed=3, client=client)


def test_draws_replay_from_their_seed_and_stay_in_bounds(plan):
    specs = campaign_specs(plan, 6, 4, seed=11)
    assert specs == campaign_specs(plan, 6, 4, seed=11)
    assert [s.seed for s in specs] != [s.seed for s in campaign_specs(plan, 6, 4, seed=12)]
    assert len({s.seed for s in specs}) == len(specs) == 6 * len(CATEGORIES)
    assert [s.category for s in specs] == list(CATEGORIES) * 6  # in turn
    nominal = load_acrobot().params
    for spec in specs:
        assert spec == sample_trial(spec.category, spec.seed, 4, plan, nominal)
    d, step, mu = plan.durations, plan.command.step, plan.command.mu
    cycle = sum(d.values())
    windows = {"B": (0.0, d["B"]), "F": (d["B"], d["B"] + d["F"])}
    windows["A"] = (windows["F"][1], windows["F"][1] + d["A"])
    for spec in specs:
        if spec.category == "model":
            for name, bound in MODEL_BOUNDS.items():
                ratio = getattr(spec.params, name) / getattr(nominal, name)
                assert abs(ratio - 1.0) <= bound
            unchanged = {"l1", "l2", "torque_limit", "velocity_limit"}
            assert all(getattr(spec.params, k) == getattr(nominal, k) for k in unchanged)
        elif spec.category == "push":
            assert [p[3] for p in spec.pushes] == ["B", "F", "A", "B"]
            for k, (t, px, pz, phase) in enumerate(spec.pushes):
                low, high = windows[phase]
                assert k * cycle + low <= t <= k * cycle + high
                assert math.hypot(px, pz) <= PUSH_MAX
        elif spec.category == "terrain":
            edges = [e for e, _ in spec.steps]
            assert edges == pytest.approx([(k + 0.5) * step for k in range(4)])
            heights = [0.0, *(h for _, h in spec.steps)]
            rises = [b - a for a, b in itertools.pairwise(heights)]
            assert max(abs(r) for r in rises) == pytest.approx(spec.size)
            assert spec.size <= STEP_MAX
            assert spec.world().ground.height(4 * step) == pytest.approx(heights[-1])
        else:
            assert MU_LOW * mu <= spec.mu <= mu and spec.size == pytest.approx(1 - spec.mu / mu)


def test_bad_draw_requests_name_the_value(plan):
    nominal = load_acrobot().params
    with pytest.raises(PlanningError, match="category='wind'"):
        sample_trial("wind", 1, 2, plan, nominal)
    with pytest.raises(PlanningError, match="seed=-1"):
        category_seeds(-1, 2)
    with pytest.raises(PlanningError, match="trials=0"):
        campaign_specs(plan, 0, 2)
    with pytest.raises(PlanningError, match="cycles=0"):
        sample_trial("push", 1, 0, plan, nominal)


def test_campaign_table_counts_every_trial(campaign, tmp_path):
    table = {row["category"]: row for row in campaign.table()}
    assert list(table) == list(CATEGORIES)
    for name, row in table.items():
        assert tuple(row) == CSV_COLUMNS
        trials = TRIALS + (name == "push")
        runs = [t for t in campaign.trials if t.spec.category == name]
        assert row["trials"] == len(runs) == trials
        assert row["survived"] == sum(t.survived for t in runs) <= trials
        assert row["cycles_completed"] == sum(t.cycles_completed for t in runs) <= trials * CYCLES
        for t in runs:
            assert t.survived == (t.reason == "")
            assert t.survived <= (t.ended == "cycles" and t.cycles_completed == CYCLES)
    paths = write_outputs(campaign, tmp_path)
    with paths["csv"].open() as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == CSV_COLUMNS
    assert [(r["category"], int(r["trials"]), int(r["survived"])) for r in rows] == [
        (r["category"], r["trials"], r["survived"]) for r in campaign.table()
    ]
    data = json.loads(paths["json"].read_text())
    assert len(data["trials"]) == len(campaign.trials)
    reached = [p for t in campaign.trials for p in t.push_survived if p is not None]
    assert len(data["pushes"]) == len(reached) >= TRIALS + 1  # every trial runs its cycle 0
    for t in campaign.trials:  # a push is judged by its cycle, if the run reached it
        if t.survived:
            assert t.push_survived == [True] * len(t.spec.pushes)
        run = len(t.push_survived) - t.push_survived.count(None)
        assert t.push_survived[:run].count(None) == 0
    assert paths["figure"].stat().st_size > 10_000


def test_negative_control_counts_as_a_failure(campaign):
    [control] = [t for t in campaign.trials if t.spec == CONTROL]
    assert not control.survived
    assert control.ended != "cycles" and control.reason.startswith("cycle 0:")
    assert control.push_survived == [False]


def test_replay_reruns_a_trial(campaign, plan):
    """The quickest drawn trial, re-run here from its category and seed, ends as on its worker."""
    drawn = min((t for t in campaign.trials if t.spec != CONTROL), key=lambda t: t.wall)
    spec, result = replay(drawn.spec.category, drawn.spec.seed, CYCLES, plan=plan)
    assert spec == drawn.spec
    assert result.ended == drawn.ended
    assert sum(c.outcome == "ok" for c in result.cycles) == drawn.cycles_completed


def test_command_line_runs_a_serial_campaign(plan, gait_cache, tmp_path, capsys):
    argv = ["--trials", "1", "--cycles", "1", "--serial", "--categories", "push"]
    assert campaign_main([*argv, "--out", str(tmp_path), "--cache", str(gait_cache)]) == 0
    printed = capsys.readouterr().out
    [seed] = category_seeds(0, 1)["push"]
    assert f"[1/1] push seed={seed} " in printed and "wall " in printed
    with (tmp_path / "robustness.csv").open() as f:
        [row] = list(csv.DictReader(f))
    assert (row["category"], row["trials"]) == ("push", "1")


class _FailingSimulator:
    """pinhop's simulator, raising ``error`` on its first run that starts after ``after`` [s]
    (as the event cap or a non-finite state would, mid-trial)."""

    def __init__(self, error: Exception, after: float) -> None:
        self.error, self.after = error, after

    def __call__(self, *args, **kwargs):
        from pinhop.sim.simulate import simulate

        if kwargs["t0"] > self.after:
            raise self.error
        return simulate(*args, **kwargs)


def _failing_gait(monkeypatch, error: Exception, after: float) -> None:
    simulator = _FailingSimulator(error, after)
    monkeypatch.setattr(
        pinhop.campaign.trials, "run_gait", lambda *a, **k: run_gait(*a, simulator=simulator, **k)
    )


def test_a_trial_whose_simulation_raises_is_a_counted_failure(plan, monkeypatch):
    """The error of cycle 1 (its phase B, after cycle 0 ran whole) fails the trial, with its
    reason and its push's verdict; the campaign counts it."""
    cycle = sum(plan.durations.values())
    error = SimulationError("101 hybrid events by t=3.9 s reached max_events=100")
    _failing_gait(monkeypatch, error, after=1.01 * cycle)
    pushes = ((0.3, 0.0, 0.0, "B"), (cycle + 0.3, 0.0, 0.0, "B"))  # null pushes: no effect
    spec = TrialSpec("push", seed=7, cycles=2, size=0.0, pushes=pushes)
    campaign = run_campaign(plan, [spec])
    [trial] = campaign.trials
    assert not trial.survived and trial.ended == "error"
    assert trial.reason == f"cycle 1: SimulationError: {error}"
    assert trial.cycles_completed == 1
    assert trial.push_survived == [None, False]  # cycle 0's verdict went with the run
    assert math.isnan(trial.touchdown_error)
    [row] = campaign.table()
    assert (row["trials"], row["survived"], row["cycles_completed"]) == (1, 0, 1)
    assert json.loads(json.dumps(campaign.to_json()))["trials"][0]["ended"] == "error"


def test_a_programming_error_in_a_trial_still_raises(plan, monkeypatch):
    """Negative control: an exception that is not pinhop's (a bug) is not a failed trial."""
    _failing_gait(monkeypatch, TypeError("unsupported operand"), after=-1.0)
    spec = TrialSpec("push", seed=7, cycles=1, size=0.0, pushes=((0.3, 0.0, 0.0, "B"),))
    with pytest.raises(TypeError, match="unsupported operand"):
        run_trial(spec, plan)
