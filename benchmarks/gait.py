"""Speed of the gait: planning (cold, cached, a family of commands), the closed loop at 1 kHz
and in continuous time, the controller tick per mode, where the closed loop's time goes, and
MuJoCo's passive reference.

Run: ``python benchmarks/gait.py [--cycles N] [--repeat N] [--no-continuous] [--no-family]``
(on one core, e.g. ``taskset -c 1``). Prints, on this machine:
- the simulator's step route: the compiled kernel (:mod:`pinhop.compiled`; the time to build or
  load it) or Pinocchio's;
- planning the nominal cycle cold (no plan cache; from the shipped seed, the solver built in
  this process), cached, and a family of 5 commands;
- the closed-loop real-time factor (simulated s per wall s) at the 1 kHz control rate, re-plans
  of phase A included, the fastest of ``--repeat`` runs (a shared core's speed drifts) after a
  first run in the process (which builds the re-planner's NLP, once per process), on the wall
  clock and on the process's CPU time (the two differ on a shared core), and in continuous time
  (DOP853, rtol = atol = 1e-10, one cycle);
- the controller tick (state -> torque) median, p99 and max per mode, at 1 kHz, on the wall
  clock and on the CPU time (without the time the process waits for a shared core), from one
  more run with the ticks and the parts below timed (the CPU clock is a system call, a few us
  here: outside the wall-clock interval, inside the CPU one);
- where the 1 kHz run's wall time goes: the simulator (integrator, events, log), the ticks,
  the phase-A re-plans (IPOPT), the tracking tables (the controller's setup and a re-planned
  phase A), the cycle metrics, the rest; the simulator per tick; and the real-time factor of
  the simulator and the ticks alone;
- MuJoCo's passive RK4 at 1 ms on the same robot (pinhop.sim.mujoco.diagnostics.passive_speed),
  measured right before and right after the 1 kHz runs (a shared core's speed drifts), and the ratio
  of the 1 kHz closed loop to it (line ``ratio to MuJoCo passive RK4:``).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

from pinhop import load_acrobot
from pinhop.compiled.check import load_kernel
from pinhop.control.tracking import PhaseTracker
from pinhop.gait import GaitController, run_gait
from pinhop.gait import runner as gait_runner
from pinhop.plan import GaitCommand, plan_gait
from pinhop.plan.replan import PhaseAReplanner
from pinhop.sim import simulate as simulate_module

FAMILY = (
    GaitCommand(step=0.5, speed=0.2),
    GaitCommand(step=1.0, speed=0.3),
    GaitCommand(step=2.0, speed=0.5),
    GaitCommand(step=0.0, speed=None),
    GaitCommand(step=-1.0, speed=-0.3),
)
PARTS = {  # what the 1 kHz run's wall time is split into: (owner, attribute)
    "re-plans of phase A (IPOPT)": (PhaseAReplanner, "replan"),
    "tracking tables (controller setup, re-plans)": (PhaseTracker, "__init__"),
    "cycle metrics": (gait_runner, "_cycle_metrics"),
}
_SAMPLED = "sampled-data runs (simulator, ticks, events)"  # split below


@contextmanager
def timed_parts(
    ticks: dict[str, list[float]], ticks_cpu: dict[str, list[float]], parts: dict[str, float]
) -> Iterator[None]:
    """Time every controller tick per mode (wall clock and CPU time) and the ``PARTS``."""
    originals: list[tuple[Any, str, Callable]] = []

    def patch(owner: Any, name: str, make: Callable[[Callable], Callable]) -> None:
        original = getattr(owner, name)
        originals.append((owner, name, original))
        setattr(owner, name, make(original))

    def tick(torque: Callable) -> Callable:
        def timed(self, t, q, v, phase):
            mode = "F" if phase == "flight" else self.mode
            cpu = time.process_time()  # a system call here: outside the wall-clock interval
            begin = time.perf_counter()
            tau = torque(self, t, q, v, phase)
            end = time.perf_counter()
            ticks_cpu[mode].append(time.process_time() - cpu)
            ticks[mode].append(end - begin)
            return tau

        return timed

    def part(label: str) -> Callable[[Callable], Callable]:
        def make(function: Callable) -> Callable:
            def timed(*args, **kwargs):
                begin = time.perf_counter()
                try:
                    return function(*args, **kwargs)
                finally:
                    parts[label] += time.perf_counter() - begin

            return timed

        return make

    patch(GaitController, "torque", tick)
    for label, (owner, name) in PARTS.items():
        patch(owner, name, part(label))
    patch(simulate_module, "simulate_sampled", part(_SAMPLED))
    try:
        yield
    finally:
        for owner, name, original in originals:
            setattr(owner, name, original)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=3)
    parser.add_argument("--repeat", type=int, default=3, help="1 kHz runs; the fastest is shown")
    parser.add_argument("--no-continuous", action="store_true")
    parser.add_argument("--no-family", action="store_true", help="skip the family's planning")
    args = parser.parse_args()
    robot = load_acrobot()
    start = time.perf_counter()
    kernel = load_kernel(robot)
    took = time.perf_counter() - start
    route = f"the compiled kernel {kernel.path}" if kernel else "Pinocchio's (no compiled kernel)"
    print(f"simulator steps: {route}, built or loaded in {took:.2f} s")
    with tempfile.TemporaryDirectory() as cache:
        start = time.perf_counter()
        plan = plan_gait(robot, GaitCommand(), cache_dir=cache)
        cold = time.perf_counter() - start
        start = time.perf_counter()
        plan_gait(robot, GaitCommand(), cache_dir=cache)
        cached = time.perf_counter() - start
        print(f"planning the nominal cycle: cold {cold:.2f} s, cached {cached * 1e3:.1f} ms")
        if not args.no_family:
            each = []
            for command in FAMILY:
                start = time.perf_counter()
                plan_gait(robot, command, cache_dir=cache, diagnose=False)
                each.append(time.perf_counter() - start)
            print(f"planning a family of {len(FAMILY)} commands: {sum(each):.2f} s")
            for command, wall in zip(FAMILY, each, strict=True):
                print(f"  step {command.step:+.1f} m at {command.speed} m/s: {wall:.2f} s")

    start = time.perf_counter()
    run_gait(robot, plan, 1)
    print(f"first 1 kHz run in the process (builds the re-planner's NLP), one cycle: "
          f"{time.perf_counter() - start:.2f} s")  # fmt: skip
    try:
        from pinhop.sim.mujoco.diagnostics import passive_speed
    except ImportError:
        passive_speed = None
    mujoco = [passive_speed(robot, 2.0)] if passive_speed else []
    runs = []
    for _ in range(args.repeat):  # uninstrumented: the timers below cost us a tick
        start, cpu = time.perf_counter(), time.process_time()
        result = run_gait(robot, plan, args.cycles)
        runs.append((time.perf_counter() - start, time.process_time() - cpu, result))
    ticks: dict[str, list[float]] = defaultdict(list)
    ticks_cpu: dict[str, list[float]] = defaultdict(list)
    parts: dict[str, float] = defaultdict(float)
    with timed_parts(ticks, ticks_cpu, parts):
        start = time.perf_counter()
        timed = run_gait(robot, plan, args.cycles)
        timed_wall = time.perf_counter() - start
    mujoco += [passive_speed(robot, 2.0)] if passive_speed else []
    walls = ", ".join(f"{run[2].trajectory.t_end / run[0]:.2f}" for run in runs)
    wall, cpu, result = min(runs, key=lambda run: run[0])
    simulated = result.trajectory.t_end
    rtf = simulated / wall
    print(
        f"closed loop at 1 kHz, {args.cycles} cycles, the fastest of {args.repeat} runs (RTFs "
        f"{walls}): {simulated:.2f} s simulated in {wall:.2f} s, RTF {rtf:.2f} (re-plans "
        f"included; on this process's CPU time {cpu:.2f} s, RTF {simulated / cpu:.2f})"
    )
    print(
        f"  one more run with each tick and part timed: {timed_wall:.2f} s "
        f"(RTF {timed.trajectory.t_end / timed_wall:.2f}); its figures:"
    )
    for clock, times in (("wall clock", ticks), ("CPU time", ticks_cpu)):
        print(f"  controller ticks on the {clock}:")
        for mode, values in sorted(times.items()):
            us = np.array(values) * 1e6
            print(
                f"    tick {mode:<7s} median {np.median(us):7.1f} us, p99 "
                f"{np.percentile(us, 99):8.1f} us, max {us.max():9.1f} us ({us.size} ticks)"
            )
    parts["controller ticks"] = sum(sum(values) for values in ticks.values())
    sampled = parts.pop(_SAMPLED)
    # the ticks and the phase-A re-plans run inside the sampled-data runs
    simulator = sampled - parts["controller ticks"] - parts["re-plans of phase A (IPOPT)"]
    parts["simulator (integrator, events, log)"] = simulator
    parts["the rest (controller setup, logs, ...)"] = timed_wall - sum(parts.values())
    print("  where the wall time goes:")
    for label, seconds in sorted(parts.items(), key=lambda item: -item[1]):
        print(f"    {label:<46s} {seconds:6.2f} s  {100 * seconds / timed_wall:5.1f} %")
    count = sum(len(values) for values in ticks.values())
    print(
        f"  the simulator per tick: {simulator / count * 1e6:.1f} us ({count} ticks; the tick "
        "timers' own cost included, and a re-planned phase A's tracking tables if any)"
    )
    loop = simulator + parts["controller ticks"]
    print(f"  RTF of the simulator and the ticks alone: {simulated / loop:.2f}")
    if not args.no_continuous:
        start = time.perf_counter()
        slow = run_gait(robot, plan, 1, rate=None)
        wall = time.perf_counter() - start
        print(
            f"closed loop in continuous time, 1 cycle: {slow.trajectory.t_end:.2f} s simulated "
            f"in {wall:.2f} s, RTF {slow.trajectory.t_end / wall:.2f}"
        )
    if not mujoco:
        print("mujoco is not installed (pip install '.[mujoco]'): no MuJoCo reference")
        return
    for when, (factor, per_step) in zip(("before", "after"), mujoco, strict=True):
        print(
            f"MuJoCo passive RK4 at 1 ms, {when} the 1 kHz run: RTF {factor:.1f}, "
            f"{per_step:.1f} us per step"
        )
    mujoco_rtf = float(np.mean([factor for factor, _ in mujoco]))
    print(f"ratio to MuJoCo passive RK4: {rtf / mujoco_rtf:.3f} (to the mean of its two RTFs)")
    print(f"ratio of the simulator and the ticks alone: {simulated / loop / mujoco_rtf:.3f}")


if __name__ == "__main__":
    main()
