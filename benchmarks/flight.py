"""Cost of the flight controller: one tick, one prediction check, one (re-)plan.

Run: ``python benchmarks/flight.py``. Prints median wall times on this machine (one core).
"""

from __future__ import annotations

import math

from timing import median_us

from pinhop.paper.flight.controller import FlightController, flight_zeroing_torque
from pinhop.paper.flight.maps import flight_rotation
from pinhop.paper.flight.planner import FlightPlanner, ballistic_liftoff_state, exact_momentum
from pinhop.robot.model import load_acrobot
from pinhop.sim.simulate import simulate


def main() -> None:
    robot = load_acrobot()
    theta_td = (math.radians(120.0), math.radians(30.0))
    planner = FlightPlanner(robot, theta_td)
    bracket = (math.radians(-70.0), math.radians(-60.0))
    q0, v0 = ballistic_liftoff_state(robot, math.pi / 2, 2.5, math.radians(60.0), bracket, planner)
    controller = FlightController(robot, theta_td, planner)
    t = 0.1
    traj = simulate(robot, controller, q0, v0, t, "flight", mu=math.inf, max_step=0.005)
    q, v = traj.q[-1], traj.v[-1]
    plan = controller.plan
    controller.torque(t, q, v, "flight")  # the prediction check due at t, then plain ticks
    tick = median_us(lambda: controller.torque(t, q, v, "flight"), 5000)
    zeroing = median_us(lambda: flight_zeroing_torque(robot, q, v, theta_td[1]), 5000)
    check = median_us(lambda: controller.predicted_landing(t, q, v), 2000)
    rotation = median_us(lambda: flight_rotation(robot, plan.path, plan.t_f, planner.maps), 5000)
    momentum = median_us(lambda: exact_momentum(robot, q0, v0, theta_td, planner), 500)
    replan = median_us(lambda: planner.plan(0.0, q0, v0), 10)
    print(f"controller tick (tracking torque)        {tick:9.1f} us")
    print(f"c_fl of eq. (18)                         {zeroing:9.1f} us")
    print(f"prediction check (theta1(t_f), t_f)      {check:9.1f} us")
    print(f"flight_rotation (A, B)                   {rotation:9.1f} us")
    print(f"exact L_d                                {momentum:9.1f} us")
    print(f"plan with reachable interval             {replan / 1e3:9.1f} ms")


if __name__ == "__main__":
    main()
