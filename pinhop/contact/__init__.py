"""Contact: the laws of the foot on the ground (:mod:`pinhop.contact.laws`: the stance KKT, the
contact force and its cone, the touchdown impact; the sign convention of lambda is stated there)
and the pinned stance (:mod:`pinhop.contact.pinned`, the fast route; not re-exported here: it
loads the compiled kernels, a room after the laws).
"""

from pinhop.contact.laws import (
    ContactCheck,
    Impact,
    StanceDynamics,
    check_contact_force,
    foot_drift,
    foot_jacobian,
    stance_dynamics,
    stance_kkt,
    touchdown_impact,
)

__all__ = [
    "ContactCheck",
    "Impact",
    "StanceDynamics",
    "check_contact_force",
    "foot_drift",
    "foot_jacobian",
    "stance_dynamics",
    "stance_kkt",
    "touchdown_impact",
]
