"""The gait's control parts: time-varying LQR tracking of the plan (:mod:`pinhop.control.tracking`),
the stance QP (:mod:`pinhop.control.qp`), the re-touchdown chooser (:mod:`pinhop.control.retouch`)
and the landing clock (:mod:`pinhop.control.landing`); the paper's own controllers are in
:mod:`pinhop.paper`.

A controller is an object with ``torque(t, q, v, phase) -> float`` (phase "stance" or "flight")
and an optional ``on_event(event)`` hook; the simulator never knows which controller it runs.
"""
