"""Controllers of the paper's phases: lift-off (3), flight (4), touchdown (5).

A controller is an object with ``torque(t, q, v, phase) -> float`` (phase "stance" or "flight")
and an optional ``on_event(event)`` hook; the simulator never knows which controller it runs.
"""
