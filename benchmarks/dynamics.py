"""Cost of one evaluation of each dynamics quantity, raw Pinocchio and through pinhop.

Run: ``python benchmarks/dynamics.py [--repeats N]``. Prints the median wall time of one call
[us] on this machine, over N calls at a fixed state (a single core, Python overhead included).
The stance dynamics appear twice: the general route (``stance_dynamics``: foot Jacobian, drift
and ``pin.forwardDynamics``, the tests' reference) and the simulator's and the QP's fast path
(``PinnedStance``: crba, nle and a 2x2 solve).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from pinhop import load_acrobot
from pinhop.contact.laws import foot_drift, foot_jacobian, stance_dynamics, touchdown_impact
from pinhop.contact.pinned import PinnedStance


def median_us(fun: Callable[[], object], repeats: int) -> float:
    """Median wall time of one call of ``fun`` [us]."""
    for _ in range(min(repeats, 100)):
        fun()
    times = np.empty(repeats)
    for k in range(repeats):
        start = time.perf_counter()
        fun()
        times[k] = time.perf_counter() - start
    return 1e6 * float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20000, help="calls per quantity")
    args = parser.parse_args()

    robot = load_acrobot()
    model, data = robot.model, robot.model.createData()
    q = np.array([0.0, 0.0, 1.2, 0.7])
    v = np.array([0.0, 0.0, 0.8, -0.4])
    v_minus = np.array([0.3, -1.5, 0.8, -0.4])
    tau = 1.0
    tau_vec = robot.actuation() * tau
    jac, drift = foot_jacobian(robot, q), foot_drift(robot, q, v)
    pinned = PinnedStance(robot)

    cases: dict[str, Callable[[], object]] = {
        "pin.crba": lambda: pin.crba(model, data, q),
        "pin.nonLinearEffects": lambda: pin.nonLinearEffects(model, data, q, v),
        "pin.aba": lambda: pin.aba(model, data, q, v, tau_vec),
        "pin.computeCoriolisMatrix": lambda: pin.computeCoriolisMatrix(model, data, q, v),
        "pin.centerOfMass": lambda: pin.centerOfMass(model, data, q),
        "pin.jacobianCenterOfMass": lambda: pin.jacobianCenterOfMass(model, data, q),
        "pin.computeCentroidalMomentum": lambda: pin.computeCentroidalMomentum(model, data, q, v),
        "pin.computeCentroidalMap": lambda: pin.computeCentroidalMap(model, data, q),
        "Acrobot.mass_matrix": lambda: robot.mass_matrix(q),
        "Acrobot.bias": lambda: robot.bias(q, v),
        "Acrobot.flight_acceleration (aba)": lambda: robot.flight_acceleration(q, v, tau),
        "Acrobot.com": lambda: robot.com(q),
        "Acrobot.com_jacobian": lambda: robot.com_jacobian(q),
        "Acrobot.com_velocity": lambda: robot.com_velocity(q, v),
        "Acrobot.angular_momentum": lambda: robot.angular_momentum(q, v),
        "Acrobot.angular_momentum_about_foot": lambda: robot.angular_momentum_about_foot(q, v),
        "Acrobot.K": lambda: robot.K(q),
        "pin.forwardDynamics (KKT, given J)": lambda: pin.forwardDynamics(
            model, data, q, v, tau_vec, jac, drift
        ),
        "stance_dynamics (eq. (6), general)": lambda: stance_dynamics(robot, q, v, tau),
        "PinnedStance.solve (eq. (6), fast)": lambda: pinned.solve(q, v, tau),
        "PinnedStance.dynamics (checked)": lambda: pinned.dynamics(q, v, tau),
        "PinnedStance.affine": lambda: pinned.affine(q, v),
        "touchdown_impact": lambda: touchdown_impact(robot, q, v_minus),
    }
    print(f"median of {args.repeats} calls, one core, pin {pin.__version__}")
    for name, fun in cases.items():
        print(f"  {name:<38s}{median_us(fun, args.repeats):8.2f} us")


if __name__ == "__main__":
    main()
