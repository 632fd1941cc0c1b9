"""The gait's control parts: time-varying LQR tracking of the plan and the re-touchdown chooser
(the paper's own controllers are in :mod:`pinhop.paper`).

A controller is an object with ``torque(t, q, v, phase) -> float`` (phase "stance" or "flight")
and an optional ``on_event(event)`` hook; the simulator never knows which controller it runs.
"""
