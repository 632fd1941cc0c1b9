"""Speed of the continuous gait: real-time factor, controller tick, cycle planning.

Run: ``python benchmarks/gait.py [--cycles N]``. Prints, on this machine (one core):
- the closed-loop simulation speed as a real-time factor (simulated s per wall s) at the
  simulator's default tolerances (DOP853, rtol = atol = 1e-10, the tests' setting);
- the median controller tick (state -> torque, every phase, QP included), over all the calls
  the simulator made, and per sub-phase;
- the planning time of one cycle, cold (empty cache) and cached.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections import defaultdict

import numpy as np

from pinhop import load_acrobot
from pinhop.gait import GaitController, GaitTargets, plan_cycle, run_gait


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=2)
    args = parser.parse_args()
    robot = load_acrobot()
    with tempfile.TemporaryDirectory() as cache:
        start = time.perf_counter()
        plan_cycle(robot, GaitTargets(), cache_dir=cache)
        cold = time.perf_counter() - start
        start = time.perf_counter()
        plan = plan_cycle(robot, GaitTargets(), cache_dir=cache)
        cached = time.perf_counter() - start
    print(f"planning one cycle: cold {cold:.2f} s, cached {cached * 1e3:.1f} ms")

    ticks: dict[str, list[float]] = defaultdict(list)
    torque = GaitController.torque

    def timed(self, t, q, v, phase):
        begin = time.perf_counter()
        tau = torque(self, t, q, v, phase)
        name = "flight" if phase == "flight" else self.stance_phase(t)[0]
        ticks[name].append(time.perf_counter() - begin)
        return tau

    GaitController.torque = timed
    start = time.perf_counter()
    result = run_gait(robot, plan, args.cycles)
    wall = time.perf_counter() - start
    GaitController.torque = torque
    simulated = result.trajectory.t_end - result.trajectory.t[0]
    print(
        f"closed loop: {simulated:.2f} s simulated in {wall:.2f} s wall, real-time factor "
        f"{simulated / wall:.2f} ({args.cycles} cycles, rtol = atol = 1e-10)"
    )
    every = np.concatenate([np.array(v) for v in ticks.values()])
    print(f"controller tick: median {np.median(every) * 1e6:.1f} us over {every.size} calls")
    for name, values in ticks.items():
        print(f"  {name:<8s} median {np.median(values) * 1e6:8.1f} us ({len(values)} calls)")


if __name__ == "__main__":
    main()
