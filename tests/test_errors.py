"""Bad input raises the right PinhopError, with a message naming the bad value and the expected one.

(The simulator's bad inputs, a controller returning NaN and a stance start with the foot off the
ground, are tested with the simulator.)
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from pinhop import AcrobotParams, ModelError, PinhopError, StateError, load_acrobot
from pinhop.contact.laws import stance_dynamics, touchdown_impact
from pinhop.robot.model import DEFAULT_URDF_PATH

URDF = DEFAULT_URDF_PATH.read_text()


@pytest.fixture(scope="module")
def robot():
    return load_acrobot()


def write_urdf(tmp_path, text: str):
    path = tmp_path / "robot.urdf"
    path.write_text(text)
    return path


def edit(old: str, new: str, count: int = 1) -> str:
    """The shipped URDF with `old` replaced by `new` (which must occur)."""
    assert old in URDF, old
    return URDF.replace(old, new, count)


def test_errors_are_pinhop_errors():
    assert issubclass(ModelError, PinhopError) and issubclass(StateError, PinhopError)


# ---------------------------------------------------------------------- URDF
def test_missing_urdf_file(tmp_path):
    missing = tmp_path / "nowhere" / "acrobot.urdf"
    with pytest.raises(ModelError, match=re.escape(str(missing))) as info:
        load_acrobot(missing)
    assert "not found" in str(info.value)


@pytest.mark.parametrize(
    "text",
    [URDF[: len(URDF) // 2], "", "<robot><link name='link1'></robot>", "not xml at all"],
    ids=["truncated", "empty", "unclosed", "text"],
)
def test_malformed_xml(tmp_path, text):
    path = write_urdf(tmp_path, text)
    with pytest.raises(ModelError, match="malformed URDF XML") as info:
        load_acrobot(path)
    assert str(path) in str(info.value)


def test_root_is_not_robot(tmp_path):
    with pytest.raises(ModelError, match=r"<sdf>, expected <robot>"):
        load_acrobot(write_urdf(tmp_path, "<sdf><model name='acrobot'/></sdf>"))


@pytest.mark.parametrize("name", ["link1", "link2"])
def test_urdf_without_link(tmp_path, name):
    text = URDF.replace(f'"{name}"', '"renamed"')
    with pytest.raises(ModelError, match=rf"\['{name}'\] missing, expected \['link1', 'link2'"):
        load_acrobot(write_urdf(tmp_path, text))


def test_urdf_without_elbow(tmp_path):
    text = edit('joint name="elbow"', 'joint name="knee"')
    with pytest.raises(ModelError, match=r"joint 'elbow' of type None, expected a 'revolute'"):
        load_acrobot(write_urdf(tmp_path, text))


@pytest.mark.parametrize("kind", ["continuous", "prismatic", "fixed"])
def test_elbow_of_wrong_type(tmp_path, kind):
    text = edit('name="elbow" type="revolute"', f'name="elbow" type="{kind}"')
    with pytest.raises(ModelError, match=rf"'elbow' of type '{kind}', expected a 'revolute'"):
        load_acrobot(write_urdf(tmp_path, text))


def test_elbow_without_effort_limit(tmp_path):
    text = edit('effort="80.0" ', "")
    with pytest.raises(ModelError, match=r"no <limit effort=\.\.\.>"):
        load_acrobot(write_urdf(tmp_path, text))


@pytest.mark.parametrize("effort", ["-3", "0", "nan", "strong"])
def test_elbow_effort_not_positive(tmp_path, effort):
    text = edit('effort="80.0"', f'effort="{effort}"')
    with pytest.raises(ModelError, match=rf"effort='{effort}', expected a finite torque limit > 0"):
        load_acrobot(write_urdf(tmp_path, text))


def test_extra_movable_joint(tmp_path):
    text = edit(
        '<joint name="tip_joint" type="fixed">',
        '<joint name="tip_joint" type="revolute"><axis xyz="0 -1 0"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/>',
    )
    with pytest.raises(ModelError, match=r"nq=5, nv=5, expected 4 and 4"):
        load_acrobot(write_urdf(tmp_path, text))


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ('<mass value="1.0"/>', '<mass value="0"/>', "m1=0.0"),
        ('<mass value="1.0"/>', '<mass value="-1.5"/>', "m1=-1.5"),
        ('iyy="0.0833333333333333"', 'iyy="0"', "I1=0.0"),
        ('iyy="0.0833333333333333"', 'iyy="-0.25"', "I1=-0.25"),
    ],
    ids=["zero-mass", "negative-mass", "zero-inertia", "negative-inertia"],
)
def test_non_positive_urdf_parameters(tmp_path, old, new, message):
    path = write_urdf(tmp_path, edit(old, new))
    with pytest.raises(ModelError, match=re.escape(message)) as info:
        load_acrobot(path)
    assert str(path) in str(info.value) and "expected a finite value > 0" in str(info.value)


def test_second_link_mass_checked_too(tmp_path):
    text = URDF.replace('<mass value="1.0"/>', '<mass value="0.0"/>').replace(
        '<mass value="0.0"/>', '<mass value="1.0"/>', 1
    )
    with pytest.raises(ModelError, match=re.escape("m2=0.0")):
        load_acrobot(write_urdf(tmp_path, text))


# ---------------------------------------------------------------------- AcrobotParams
@pytest.mark.parametrize("field", ["m1", "m2", "I1", "I2", "l1", "l2", "c1", "c2", "torque_limit"])
@pytest.mark.parametrize("value", [0.0, -1.0, math.nan, math.inf])
def test_non_positive_params(field, value):
    with pytest.raises(ModelError, match=re.escape(f"AcrobotParams.{field}={value!r}")) as info:
        AcrobotParams(**{field: value})
    assert "expected a finite value > 0" in str(info.value)


def test_non_numeric_params():
    with pytest.raises(ModelError, match=re.escape("AcrobotParams.m1='1'")):
        AcrobotParams(m1="1")


def test_load_acrobot_arguments(tmp_path):
    with pytest.raises(ModelError, match="both given, expected at most one"):
        load_acrobot(urdf_path=DEFAULT_URDF_PATH, params=AcrobotParams())
    with pytest.raises(ModelError, match="params of type dict, expected AcrobotParams"):
        load_acrobot(params={"m1": 1.0})


# ---------------------------------------------------------------------- states
BAD_SHAPES = [np.zeros(3), np.zeros(5), np.zeros((4, 1)), np.zeros((2, 2)), 0.0, [0.0, 1.0]]


@pytest.mark.parametrize("bad", BAD_SHAPES, ids=lambda b: f"shape{np.shape(b)}")
def test_q_and_v_of_wrong_shape(robot, bad):
    shape = re.escape(str(np.shape(bad)))
    with pytest.raises(StateError, match=rf"q\.shape={shape}, expected \(4,\)"):
        robot.mass_matrix(bad)
    with pytest.raises(StateError, match=rf"q\.shape={shape}, expected \(4,\)"):
        robot.com(bad)
    with pytest.raises(StateError, match=rf"v\.shape={shape}, expected \(4,\)"):
        robot.bias(np.zeros(4), bad)
    with pytest.raises(StateError, match=rf"v\.shape={shape}, expected \(4,\)"):
        robot.angular_momentum(np.zeros(4), bad)
    with pytest.raises(StateError, match=rf"v\.shape={shape}"):
        stance_dynamics(robot, np.zeros(4), bad, 0.0)
    with pytest.raises(StateError, match=rf"q\.shape={shape}"):
        touchdown_impact(robot, bad, np.zeros(4))


@pytest.mark.parametrize("bad_value", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("index", [0, 3])
def test_non_finite_state(robot, bad_value, index):
    bad = np.zeros(4)
    bad[index] = bad_value
    shown = re.escape(str(bad))
    with pytest.raises(StateError, match=rf"q={shown} is not finite, expected finite"):
        robot.kinetic_energy(bad, np.zeros(4))
    with pytest.raises(StateError, match=rf"v={shown} is not finite, expected finite"):
        robot.kinetic_energy(np.zeros(4), bad)
    with pytest.raises(StateError, match=rf"v={shown} is not finite"):
        touchdown_impact(robot, np.zeros(4), bad)
    with pytest.raises(StateError, match=rf"q={shown} is not finite"):
        robot.flight_acceleration(bad, np.zeros(4), 0.0)


def test_non_numeric_state(robot):
    with pytest.raises(StateError, match=r"q='abcd' is not numeric, expected 4 floats"):
        robot.com("abcd")
    with pytest.raises(StateError, match=r"v=\[0, 0, 'x', 0\] is not numeric"):
        robot.com_velocity(np.zeros(4), [0, 0, "x", 0])


def test_lists_are_accepted(robot):
    """Not an error: any sequence of 4 numbers is a state."""
    np.testing.assert_array_equal(robot.com([0, 0, 0, 0]), robot.com(np.zeros(4)))


# ---------------------------------------------------------------------- the bad value as data
def test_errors_carry_the_bad_value(robot):
    """The error names the input at fault and carries its value and what was expected, as
    attributes beside the message (which is unchanged)."""
    from pinhop import Ground, Push, World
    from pinhop.errors import PlanningError
    from pinhop.plan.command import GaitCommand
    from pinhop.sim.simulate import simulate

    q0 = np.array([0.0, 0.0, math.pi / 2, 0.0])
    with pytest.raises(StateError) as info:
        simulate(robot, lambda t, q, v, phase: 0.0, q0, np.zeros(4), 0.1, rate=-1)
    error = info.value
    assert (error.name, error.value) == ("rate", -1)
    assert error.expected in str(error) and str(error).startswith("rate=-1, expected")
    with pytest.raises(StateError) as info:
        robot.check_q(np.zeros(3))
    assert info.value.name == "q" and info.value.value.shape == (3,)
    with pytest.raises(ModelError) as info:
        AcrobotParams(m1=-2.0)
    assert (info.value.name, info.value.value) == ("m1", -2.0)
    with pytest.raises(ModelError) as info:
        World(mu=0.0)
    assert (info.value.name, info.value.value) == ("mu", 0.0)
    with pytest.raises(ModelError) as info:
        Ground(edges=(1.0, 0.5), heights=(0.0, 0.1, 0.2))
    assert (info.value.name, info.value.value) == ("edges", (1.0, 0.5))
    with pytest.raises(StateError) as info:
        Push(t=math.nan, impulse=(1.0, 0.0))
    assert info.value.name == "Push"
    with pytest.raises(PlanningError) as info:
        GaitCommand(step=20.0)
    assert (info.value.name, info.value.value) == ("step", 20.0)
    plain = PinhopError("no value")
    assert (plain.name, plain.value, plain.expected, str(plain)) == (None, None, None, "no value")
