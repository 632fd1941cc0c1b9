"""Speed of the gait: planning (cold, cached, a family of commands), the closed loop at 1 kHz
and in continuous time, the controller tick per mode, and MuJoCo's passive reference.

Run: ``python benchmarks/gait.py [--cycles N] [--no-continuous]``. Prints, on this machine:
- planning the nominal cycle cold (no plan cache; from the shipped seed, the solver built in
  this process), cached, and a family of 5 commands;
- the closed-loop real-time factor (simulated s per wall s) at the 1 kHz control rate and in
  continuous time (DOP853, rtol = atol = 1e-10), re-plans of phase A included;
- the controller tick (state -> torque) median, p99 and max per mode, at 1 kHz;
- MuJoCo's passive RK4 at 1 ms on the same robot (pinhop.mujoco_plant.passive_speed) and the
  ratio of the 1 kHz closed loop to it (line ``ratio to MuJoCo passive RK4:``).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections import defaultdict

import numpy as np

from pinhop import load_acrobot
from pinhop.gait import GaitController, run_gait
from pinhop.plan import GaitCommand, plan_gait

FAMILY = (
    GaitCommand(step=0.5, speed=0.2),
    GaitCommand(step=1.0, speed=0.3),
    GaitCommand(step=2.0, speed=0.5),
    GaitCommand(step=0.0, speed=None),
    GaitCommand(step=-1.0, speed=-0.3),
)


def _timed(calls: dict[str, list[float]]):
    torque = GaitController.torque

    def timed(self, t, q, v, phase):
        begin = time.perf_counter()
        tau = torque(self, t, q, v, phase)
        calls["F" if phase == "flight" else self.mode].append(time.perf_counter() - begin)
        return tau

    return torque, timed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=3)
    parser.add_argument("--no-continuous", action="store_true")
    args = parser.parse_args()
    robot = load_acrobot()
    with tempfile.TemporaryDirectory() as cache:
        start = time.perf_counter()
        plan = plan_gait(robot, GaitCommand(), cache_dir=cache)
        cold = time.perf_counter() - start
        start = time.perf_counter()
        plan_gait(robot, GaitCommand(), cache_dir=cache)
        cached = time.perf_counter() - start
        start = time.perf_counter()
        for command in FAMILY:
            plan_gait(robot, command, cache_dir=cache, diagnose=False)
        family = time.perf_counter() - start
    print(f"planning the nominal cycle: cold {cold:.2f} s, cached {cached * 1e3:.1f} ms")
    print(f"planning a family of {len(FAMILY)} commands: {family:.2f} s")

    calls: dict[str, list[float]] = defaultdict(list)
    original, timed = _timed(calls)
    GaitController.torque = timed
    start = time.perf_counter()
    result = run_gait(robot, plan, args.cycles)
    wall = time.perf_counter() - start
    GaitController.torque = original
    simulated = result.trajectory.t_end
    rtf = simulated / wall
    print(f"closed loop at 1 kHz: {simulated:.2f} s simulated in {wall:.2f} s, RTF {rtf:.2f}")
    for mode, values in sorted(calls.items()):
        us = np.array(values) * 1e6
        print(
            f"  tick {mode:<7s} median {np.median(us):7.1f} us, p99 {np.percentile(us, 99):8.1f}"
            f" us, max {us.max():9.1f} us ({us.size} ticks)"
        )
    if not args.no_continuous:
        start = time.perf_counter()
        slow = run_gait(robot, plan, 1, rate=None)
        wall = time.perf_counter() - start
        print(
            f"closed loop in continuous time: {slow.trajectory.t_end:.2f} s simulated in "
            f"{wall:.2f} s, RTF {slow.trajectory.t_end / wall:.2f}"
        )
    try:
        from pinhop.mujoco_plant import passive_speed
    except ImportError:
        print("mujoco is not installed (pip install '.[mujoco]'): no MuJoCo reference")
        return
    mujoco_rtf, us_per_step = passive_speed(robot, 2.0)
    print(f"MuJoCo passive RK4 at 1 ms: RTF {mujoco_rtf:.1f}, {us_per_step:.1f} us per step")
    print(f"ratio to MuJoCo passive RK4: {rtf / mujoco_rtf:.3f}")


if __name__ == "__main__":
    main()
