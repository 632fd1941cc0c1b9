"""The paper's flight (section 4): the planar maps, the theta2 paths and the planner, the attitude
controller.
"""

from pinhop.paper.flight.controller import (
    STALE_AFTER,
    FlightController,
    FlightReference,
    PDHoldController,
    flight_output,
    flight_reference,
    flight_zeroing_torque,
)
from pinhop.paper.flight.maps import (
    NoTouchdownError,
    PlanarMaps,
    Theta2Path,
    UnreachablePostureError,
    flight_rotation,
    landing_time,
)
from pinhop.paper.flight.planner import (
    FlightPlan,
    FlightPlanner,
    ballistic_liftoff_state,
    exact_momentum,
)

__all__ = [
    "STALE_AFTER",
    "FlightController",
    "FlightPlan",
    "FlightPlanner",
    "FlightReference",
    "NoTouchdownError",
    "PDHoldController",
    "PlanarMaps",
    "Theta2Path",
    "UnreachablePostureError",
    "ballistic_liftoff_state",
    "exact_momentum",
    "flight_output",
    "flight_reference",
    "flight_rotation",
    "flight_zeroing_torque",
    "landing_time",
]
