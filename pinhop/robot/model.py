"""The acrobot model: URDF loading onto a planar floating base, and the dynamics of section 2.

Conventions (fixed, see shared/DESIGN.md): the sagittal plane is Pinocchio's x-z plane, z up,
gravity (0, 0, -9.81). The configuration is q = (x, z, theta1, theta2) and the velocity
v = (xdot, zdot, theta1dot, theta2dot): (x, z) is the foot (the paper's point O, the free end of
link 1), theta1 the absolute angle of link 1 from the +x axis and theta2 the angle of link 2
relative to link 1, both counter-clockwise. Counter-clockwise is a positive rotation about -y,
hence every joint axis is (0, -1, 0).

The planar base is built in code from a PX and a PZ joint; the URDF (robot only) is loaded with a
``JointModelRevoluteUnaligned((0, -1, 0))`` root and appended onto the PZ joint. A composite root
joint would load too, but gives silently wrong Coriolis matrices and time variations (Pinocchio
issue #2053).
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import asdict, dataclass
from importlib import resources
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pinocchio as pin

from pinhop.errors import ModelError, StateError

__all__ = ["DEFAULT_URDF_PATH", "NQ", "Acrobot", "AcrobotParams", "load_acrobot"]

NQ = 4
_AXIS = np.array([0.0, -1.0, 0.0])
_REQUIRED_LINKS = ("link1", "link2", "tip")


def _default_urdf_path() -> Path:
    """The shipped URDF: inside the installed wheel, or the repository's ``urdf/`` folder."""
    packaged = Path(str(resources.files("pinhop"))) / "urdf" / "acrobot.urdf"
    if packaged.is_file():
        return packaged
    return Path(__file__).resolve().parents[2] / "urdf" / "acrobot.urdf"


DEFAULT_URDF_PATH = _default_urdf_path()


@dataclass(frozen=True)
class AcrobotParams:
    """Physical parameters of the two-link acrobot.

    Attributes:
        m1: mass of link 1 [kg].
        m2: mass of link 2 [kg].
        l1: length of link 1, foot to elbow [m].
        l2: length of link 2, elbow to tip [m].
        c1: distance from the foot to the CoM of link 1 [m].
        c2: distance from the elbow to the CoM of link 2 [m].
        I1: inertia of link 1 about its CoM, about the plane normal [kg m^2].
        I2: inertia of link 2 about its CoM, about the plane normal [kg m^2].
        torque_limit: elbow torque limit |tau| <= torque_limit [N m].
        velocity_limit: elbow speed limit |theta2dot| <= velocity_limit [rad/s] (the URDF's
            ``velocity``; 20 rad/s, about 190 rpm at the joint, is what a geared hobby-grade
            or small industrial servo of this torque class reaches).
    """

    m1: float = 1.0
    m2: float = 1.0
    l1: float = 1.0
    l2: float = 1.0
    c1: float = 0.5
    c2: float = 0.5
    I1: float = 1.0 / 12.0
    I2: float = 1.0 / 12.0
    torque_limit: float = 80.0
    velocity_limit: float = 20.0

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ModelError(
                    f"AcrobotParams.{name}={value!r}, expected a finite value > 0",
                    name=name,
                    value=value,
                    expected="a finite value > 0",
                )

    def to_urdf(self) -> str:
        """A URDF of the robot with these parameters (same structure as ``urdf/acrobot.urdf``)."""
        r = 0.025

        def link(name: str, m: float, c: float, inertia: float, length: float, rgba: str) -> str:
            return f"""
  <link name="{name}">
    <inertial>
      <origin xyz="{c!r} 0 0" rpy="0 0 0"/>
      <mass value="{m!r}"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="{inertia!r}" iyz="0" izz="{inertia!r}"/>
    </inertial>
    <visual>
      <origin xyz="{length / 2!r} 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="{r}" length="{length!r}"/></geometry>
      <material name="{name}_color"><color rgba="{rgba}"/></material>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="{1.7 * r}"/></geometry>
      <material name="{name}_joint"><color rgba="0.1 0.1 0.1 1"/></material>
    </visual>
  </link>"""

        return f"""<?xml version="1.0"?>
<robot name="acrobot">{link("link1", self.m1, self.c1, self.I1, self.l1, "0.15 0.35 0.8 1")}
  <joint name="elbow" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="{self.l1!r} 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-100" upper="100" effort="{self.torque_limit!r}"
      velocity="{self.velocity_limit!r}"/>
  </joint>{link("link2", self.m2, self.c2, self.I2, self.l2, "0.9 0.45 0.1 1")}
  <joint name="tip_joint" type="fixed">
    <parent link="link2"/>
    <child link="tip"/>
    <origin xyz="{self.l2!r} 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tip"/>
</robot>
"""


def _check_urdf_structure(xml: str, source: str) -> None:
    """Raise ModelError unless the XML is a URDF with link1, link2, tip and a revolute elbow."""
    try:
        root = ElementTree.fromstring(xml)
    except ElementTree.ParseError as exc:
        raise ModelError(f"{source}: malformed URDF XML ({exc})") from None
    if root.tag != "robot":
        raise ModelError(f"{source}: root element is <{root.tag}>, expected <robot>")
    links = {link.get("name") for link in root.findall("link")}
    missing = [name for name in _REQUIRED_LINKS if name not in links]
    if missing:
        raise ModelError(f"{source}: links {missing} missing, expected {list(_REQUIRED_LINKS)}")
    joints = {joint.get("name"): joint for joint in root.findall("joint")}
    elbow = joints.get("elbow")
    if elbow is None or elbow.get("type") != "revolute":
        kind = None if elbow is None else elbow.get("type")
        raise ModelError(f"{source}: joint 'elbow' of type {kind!r}, expected a 'revolute' joint")
    limit = elbow.find("limit")
    effort = None if limit is None else limit.get("effort")
    if effort is None:
        raise ModelError(f"{source}: joint 'elbow' has no <limit effort=...>, expected one")
    try:
        effort_ok = math.isfinite(float(effort)) and float(effort) > 0
    except ValueError:
        effort_ok = False
    if not effort_ok:
        raise ModelError(
            f"{source}: joint 'elbow' effort={effort!r}, expected a finite torque limit > 0 [N m]"
        )
    for link_name in ("link1", "link2"):
        if root.find(f"link[@name='{link_name}']/inertial") is None:
            raise ModelError(f"{source}: link {link_name!r} has no <inertial>, expected one")


class Acrobot:
    """The planar acrobot on its floating base, with the quantities of the paper's section 2.

    Build it with :func:`load_acrobot`. Methods take q (4,) and v (4,) as numpy arrays and run
    the Pinocchio computations on the robot's own ``data``.

    Attributes:
        model: Pinocchio model, q = (x, z, theta1, theta2).
        data: Pinocchio data of ``model``.
        visual_model: visual GeometryModel (for meshcat).
        params: parameters read back from the loaded model (not from code).
        urdf_xml: the URDF text the robot was built from (cache keys hash it).
        total_mass: m1 + m2 [kg].
        torque_limit: elbow torque limit [N m].
        velocity_limit: elbow speed limit [rad/s].
        g: gravity's magnitude in the model [m/s^2].
        weight: total_mass * g [N].
    """

    def __init__(self, urdf_xml: str, source: str = "<string>") -> None:
        _check_urdf_structure(urdf_xml, source)
        base = pin.Model()
        joint_x = base.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "base_x")
        joint_z = base.addJoint(joint_x, pin.JointModelPZ(), pin.SE3.Identity(), "base_z")
        base_frame = base.addJointFrame(joint_z)
        try:
            arm = pin.buildModelFromXML(urdf_xml, pin.JointModelRevoluteUnaligned(_AXIS), "theta1")
            arm_visual = pin.buildGeomFromUrdfString(arm, urdf_xml, pin.GeometryType.VISUAL)
        except (RuntimeError, ValueError) as exc:
            raise ModelError(f"{source}: Pinocchio could not load the URDF ({exc})") from None
        self.model, self.visual_model = pin.appendModel(
            base, arm, pin.GeometryModel(), arm_visual, base_frame, pin.SE3.Identity()
        )
        if self.model.nq != NQ or self.model.nv != NQ:
            raise ModelError(
                f"{source}: model has nq={self.model.nq}, nv={self.model.nv}, expected 4 and 4 "
                "(use a 'revolute' elbow, not 'continuous', and no other movable joint)"
            )
        self.data = self.model.createData()
        self.urdf_xml = urdf_xml
        self.foot_frame = self.model.getFrameId("link1")
        self.elbow_frame = self.model.getFrameId("link2")
        self.tip_frame = self.model.getFrameId("tip")
        self.params = self._read_params(source)
        self.total_mass = self.params.m1 + self.params.m2
        self.torque_limit = self.params.torque_limit
        self.velocity_limit = self.params.velocity_limit
        self.g = float(-self.model.gravity.linear[2])
        self.weight = self.total_mass * self.g

    def _read_params(self, source: str) -> AcrobotParams:
        model = self.model
        link1 = model.getJointId("theta1")
        elbow = model.getJointId("elbow")
        values = {}
        for k, joint in ((1, link1), (2, elbow)):
            inertia = model.inertias[joint]
            lever = np.asarray(inertia.lever)
            if abs(lever[1]) > 1e-12 or abs(lever[2]) > 1e-12:
                raise ModelError(
                    f"{source}: link{k} CoM at {lever}, expected it on the link's x axis"
                )
            values[f"m{k}"] = float(inertia.mass)
            values[f"c{k}"] = float(lever[0])
            values[f"I{k}"] = float(np.asarray(inertia.inertia)[1, 1])
        elbow_offset = np.asarray(model.jointPlacements[elbow].translation)
        tip_offset = np.asarray(model.frames[self.tip_frame].placement.translation)
        values["l1"] = float(elbow_offset[0])
        values["l2"] = float(tip_offset[0])
        values["torque_limit"] = float(model.effortLimit[model.joints[elbow].idx_v])
        values["velocity_limit"] = float(model.velocityLimit[model.joints[elbow].idx_v])
        try:
            return AcrobotParams(**values)
        except ModelError as exc:
            raise ModelError(f"{source}: {exc}") from None

    # ------------------------------------------------------------------ input checks
    @property
    def urdf_sha(self) -> str:
        """A short hash of the URDF text: what a plan, a cache entry or a compiled kernel made
        for this robot is keyed on."""
        return hashlib.sha256(self.urdf_xml.encode()).hexdigest()[:16]

    def check_q(self, q: np.ndarray) -> np.ndarray:
        """Return q as a float array of shape (4,), or raise StateError."""
        return self._check_vector(q, "q")

    def check_v(self, v: np.ndarray) -> np.ndarray:
        """Return v as a float array of shape (4,), or raise StateError."""
        return self._check_vector(v, "v")

    @staticmethod
    def _check_vector(x: np.ndarray, name: str) -> np.ndarray:
        try:
            arr = np.asarray(x, dtype=float)
        except (TypeError, ValueError):
            raise StateError(
                f"{name}={x!r} is not numeric, expected {NQ} floats",
                name=name,
                value=x,
                expected=f"{NQ} floats",
            ) from None
        if arr.shape != (NQ,):
            raise StateError(
                f"{name}.shape={arr.shape}, expected ({NQ},) = (x, z, theta1, theta2)",
                name=name,
                value=x,
                expected=f"shape ({NQ},)",
            )
        if not np.all(np.isfinite(arr)):
            raise StateError(
                f"{name}={arr} is not finite, expected finite values",
                name=name,
                value=x,
                expected="finite values",
            )
        return arr

    # ------------------------------------------------------------------ dynamics, eqs. (1)-(4)
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) of eq. (4), 4x4 [kg, kg m, kg m^2]."""
        mass = pin.crba(self.model, self.data, self.check_q(q))
        return np.triu(mass) + np.triu(mass, 1).T

    def bias(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """C(q, v) v + G(q) of eq. (4) [N, N m]."""
        return pin.nonLinearEffects(self.model, self.data, self.check_q(q), self.check_v(v)).copy()

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """G(q) of eq. (4) [N, N m]."""
        return pin.computeGeneralizedGravity(self.model, self.data, self.check_q(q)).copy()

    def coriolis_matrix(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """A Coriolis matrix C(q, v) with Mdot = C + C^T (Pinocchio's choice)."""
        return pin.computeCoriolisMatrix(
            self.model, self.data, self.check_q(q), self.check_v(v)
        ).copy()

    def actuation(self) -> np.ndarray:
        """Selection vector S with generalized force S * tau (the elbow is the only actuator)."""
        return np.array([0.0, 0.0, 0.0, 1.0])

    # ------------------------------------------------------------------ kinematics
    def com(self, q: np.ndarray) -> np.ndarray:
        """Centre of mass (x, z) [m]."""
        return pin.centerOfMass(self.model, self.data, self.check_q(q))[[0, 2]].copy()

    def com_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Jacobian of the CoM (x, z) with respect to q, 2x4."""
        return pin.jacobianCenterOfMass(self.model, self.data, self.check_q(q))[[0, 2], :].copy()

    def com_velocity(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """CoM velocity (xdot, zdot) [m/s]."""
        pin.centerOfMass(self.model, self.data, self.check_q(q), self.check_v(v))
        return self.data.vcom[0][[0, 2]].copy()

    def com_drift(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Jdot_com(q, v) v: the CoM acceleration at zero joint acceleration [m/s^2]."""
        pin.centerOfMass(self.model, self.data, self.check_q(q), self.check_v(v), np.zeros(NQ))
        return self.data.acom[0][[0, 2]].copy()

    def _frame_position(self, q: np.ndarray, frame: int) -> np.ndarray:
        pin.framesForwardKinematics(self.model, self.data, self.check_q(q))
        return self.data.oMf[frame].translation[[0, 2]].copy()

    def foot_position(self, q: np.ndarray) -> np.ndarray:
        """Foot (x, z), the paper's point O [m]."""
        return self._frame_position(q, self.foot_frame)

    def elbow_position(self, q: np.ndarray) -> np.ndarray:
        """Elbow (x, z) [m]."""
        return self._frame_position(q, self.elbow_frame)

    def tip_position(self, q: np.ndarray) -> np.ndarray:
        """Tip of link 2 (x, z) [m]."""
        return self._frame_position(q, self.tip_frame)

    def points(self, q: np.ndarray) -> np.ndarray:
        """Foot, elbow and tip (x, z) as a 3x2 array [m] (for drawing and ground checks)."""
        pin.framesForwardKinematics(self.model, self.data, self.check_q(q))
        frames = (self.foot_frame, self.elbow_frame, self.tip_frame)
        return np.array([self.data.oMf[f].translation[[0, 2]] for f in frames])

    # ------------------------------------------------------------------ momentum and energy
    def angular_momentum(self, q: np.ndarray, v: np.ndarray) -> float:
        """Angular momentum L about the CoM, counter-clockwise positive [kg m^2/s] (eq. (7))."""
        pin.computeCentroidalMomentum(self.model, self.data, self.check_q(q), self.check_v(v))
        return -float(self.data.hg.angular[1])

    def angular_momentum_about_foot(self, q: np.ndarray, v: np.ndarray) -> float:
        """Angular momentum about the foot point, counter-clockwise positive [kg m^2/s]."""
        r = self.com(q) - self.foot_position(q)
        p = self.total_mass * self.com_velocity(q, v)
        return self.angular_momentum(q, v) + float(r[0] * p[1] - r[1] * p[0])

    def K(self, q: np.ndarray) -> tuple[float, float]:
        """(K1, K2) of eq. (7): L = K1(theta2) theta1dot + K2(theta2) theta2dot [kg m^2]."""
        centroidal_map = pin.computeCentroidalMap(self.model, self.data, self.check_q(q))
        return -float(centroidal_map[4, 2]), -float(centroidal_map[4, 3])

    def K1(self, q: np.ndarray) -> float:
        """K1(theta2) of eq. (7) [kg m^2]."""
        return self.K(q)[0]

    def K2(self, q: np.ndarray) -> float:
        """K2(theta2) of eq. (7) [kg m^2]."""
        return self.K(q)[1]

    def kinetic_energy(self, q: np.ndarray, v: np.ndarray) -> float:
        """Kinetic energy [J]."""
        return float(
            pin.computeKineticEnergy(self.model, self.data, self.check_q(q), self.check_v(v))
        )

    def potential_energy(self, q: np.ndarray) -> float:
        """Gravitational potential energy, zero at z = 0 [J]."""
        return float(pin.computePotentialEnergy(self.model, self.data, self.check_q(q)))

    def energy(self, q: np.ndarray, v: np.ndarray) -> float:
        """Total mechanical energy [J]."""
        return self.kinetic_energy(q, v) + self.potential_energy(q)

    def flight_acceleration(self, q: np.ndarray, v: np.ndarray, tau: float) -> np.ndarray:
        """Flight acceleration of eq. (4) under elbow torque tau [m/s^2, rad/s^2]."""
        return pin.aba(
            self.model, self.data, self.check_q(q), self.check_v(v), self.actuation() * tau
        ).copy()


def load_acrobot(
    urdf_path: str | Path | None = None, params: AcrobotParams | None = None
) -> Acrobot:
    """Load the acrobot onto its planar floating base.

    Args:
        urdf_path: a URDF file; default the shipped ``urdf/acrobot.urdf``.
        params: build the robot from these parameters instead, through a generated URDF
            (for sweeps and model-mismatch studies). Exclusive with ``urdf_path``.

    Returns:
        The :class:`Acrobot`, its parameters read back from the loaded model.
    """
    if urdf_path is not None and params is not None:
        raise ModelError(
            f"{urdf_path=} and {params=} both given, expected at most one",
            name="params",
            value=params,
            expected="urdf_path or params, not both",
        )
    if params is not None:
        if not isinstance(params, AcrobotParams):
            raise ModelError(
                f"params of type {type(params).__name__}, expected AcrobotParams",
                name="params",
                value=params,
                expected="AcrobotParams",
            )
        return Acrobot(params.to_urdf(), source="<AcrobotParams>")
    path = Path(urdf_path) if urdf_path is not None else DEFAULT_URDF_PATH
    if not path.is_file():
        raise ModelError(
            f"URDF file {str(path)!r} not found, expected an existing .urdf file",
            name="urdf_path",
            value=urdf_path,
            expected="an existing .urdf file",
        )
    return Acrobot(path.read_text(), source=str(path))
