"""Every bad input of robots.load raises the project's own error type with an exact, one-line message;
user MJCF and URDF files that are fine load and compute the right kinematics.

The MuJoCo parts of the messages are those of mujoco 4.0.1, which the project pins.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import robots
from robots import IKBenchError, InputError, ModelError, UnknownNameError

KNOWN = "gen3, iiwa14, iiwa7, panda, planar2, planar3, scara, ur5e, ur5e-rail"


def body(inner: str, *, before: str = "", after: str = "", attrs: str = 'name="b"') -> str:
    """A one-body MJCF around ``inner`` (the body's contents), line by line so that line numbers are known."""
    return (f"<mujoco>\n{before}  <worldbody>\n    <body {attrs}>\n{inner}    </body>\n  </worldbody>\n"
            f"{after}</mujoco>\n")


ONE_HINGE = '      <joint name="j"/>\n      <geom size="0.1"/>\n      <site name="ee"/>\n'


def write(tmp_path: Path, name: str, text: str | bytes) -> Path:
    p = tmp_path / name
    p.write_bytes(text if isinstance(text, bytes) else text.encode())
    return p


def load_error(cls, *args, **kwargs) -> str:
    """The message of the error robots.load raises; it must be exactly of type ``cls`` and one line."""
    with pytest.raises(IKBenchError) as e:
        robots.load(*args, **kwargs)
    assert type(e.value) is cls, f"{type(e.value).__name__}: {e.value}"
    msg = str(e.value)
    assert "\n" not in msg
    return msg


# --- unknown names ------------------------------------------------------------------------------

@pytest.mark.parametrize("name,message", [
    ("pandda", f"unknown robot 'pandda'; known: {KNOWN}; did you mean 'panda'?"),
    ("ur5", f"unknown robot 'ur5'; known: {KNOWN}; did you mean 'ur5e'?"),
    ("planar4", f"unknown robot 'planar4'; known: {KNOWN}; did you mean 'planar3'?"),
    ("Panda", f"unknown robot 'Panda'; known: {KNOWN}; did you mean 'panda'?"),
    ("kuka", f"unknown robot 'kuka'; known: {KNOWN}"),
    ("", f"unknown robot ''; known: {KNOWN}"),
])
def test_unknown_robot_name_lists_the_known_ones_and_the_closest(name, message):
    """An unknown name raises UnknownNameError listing the robots and, when one is close, suggesting it."""
    assert load_error(UnknownNameError, name) == message


def test_unknown_name_error_is_an_input_error_and_a_value_error():
    """UnknownNameError sits under InputError, ValueError and IKBenchError, and keeps its parts."""
    with pytest.raises(ValueError) as e:
        robots.load("pandda")
    err = e.value
    assert isinstance(err, UnknownNameError) and isinstance(err, InputError) and isinstance(err, IKBenchError)
    assert (err.kind, err.name, err.valid) == ("robot", "pandda", robots.names())


def test_a_path_object_naming_a_builtin_robot_loads_it():
    """Path('panda') is the built-in panda, not an unknown robot 'panda'."""
    assert robots.load(Path("panda")).name == "panda"


# --- missing files ------------------------------------------------------------------------------

def test_missing_file_raises_model_error(tmp_path):
    """A path to a file that does not exist raises ModelError naming the path."""
    p = tmp_path / "nope.xml"
    assert load_error(ModelError, str(p)) == f"robot model file not found: {p}"
    assert load_error(ModelError, p) == f"robot model file not found: {p}"
    assert load_error(ModelError, "arm.urdf") == "robot model file not found: arm.urdf"
    assert load_error(ModelError, "models/arm") == "robot model file not found: models/arm"


def test_a_directory_is_not_a_model_file(tmp_path):
    """A directory given as the model raises ModelError naming it a directory, not IsADirectoryError."""
    assert load_error(ModelError, str(tmp_path) + "/") == f"robot model path is a directory, not a file: {tmp_path}/"


# --- files MuJoCo cannot read or compile: MuJoCo's message, with the file and line -----------------

@pytest.mark.parametrize("text,message", [
    (body(ONE_HINGE + "      <bogus/>\n"),
     "cannot load robot model {p}: XML Error: Schema violation: unrecognized element Element 'bogus', line 7"),
    (body('      <joint name="j" range="0 1 2"/>\n      <geom size="0.1"/>\n      <site name="ee"/>\n'),
     "cannot load robot model {p}: XML Error: attribute 'range' has too much data Element 'joint', line 4"),
    ('<mujoco>\n  <worldbody>\n    <body name="a">\n      <joint name="j"/>\n  </worldbody>\n</mujoco>\n',
     "cannot load robot model {p}: XML parse error 14: Error=XML_ERROR_MISMATCHED_ELEMENT ErrorID=14 (0xe) "
     "Line number=3: XMLElement name=body"),
    ("not xml at all",
     "cannot load robot model {p}: XML parse error 8: Error=XML_ERROR_PARSING_TEXT ErrorID=8 (0x8) Line number=1"),
    ("", "cannot load robot model {p}: ParseXML: empty file '{p}'"),
    (body(ONE_HINGE, after='  <actuator>\n    <motor joint="nope"/>\n  </actuator>\n'),
     "cannot compile robot model {p}: Error: unknown transmission target 'nope' for actuator id = 0 "
     "Element name '', id 0, line 10"),
    (body(ONE_HINGE + '      <joint name="j" type="slide"/>\n'),
     "cannot load robot model {p}: XML Error: Error: repeated name 'j' in joint Element 'joint', line 7"),
    (body(ONE_HINGE + '      <inertial pos="0 0 0" mass="nan" diaginertia="1 1 1"/>\n'),
     "cannot compile robot model {p}: Error: mass and inertia of moving bodies must be larger than mjMINVAL "
     "Element name 'b', id 1, line 3"),
])
def test_mjcf_that_mujoco_rejects_gives_mujocos_message_with_file_and_line(tmp_path, text, message):
    """Parse and compile errors raise ModelError: the file, then MuJoCo's message with its line number."""
    p = write(tmp_path, "arm.xml", text)
    assert load_error(ModelError, str(p)) == message.format(p=p)


def test_file_that_is_not_utf8_is_refused_with_the_line(tmp_path):
    """A Latin-1 name (byte 0xe9 on line 3) raises ModelError instead of a UnicodeDecodeError later."""
    p = write(tmp_path, "arm.xml", body(ONE_HINGE, attrs='name="b\xe9"').encode("latin-1"))
    assert load_error(ModelError, str(p)) == f"cannot load robot model {p}: not UTF-8 text (byte 0xe9, line 3)"


@pytest.mark.parametrize("text,message", [
    (body(ONE_HINGE, attrs='name="b" pos="nan 0 0"'), "body 'b' has a non-finite pos [nan, 0.0, 0.0]"),
    (body('      <joint name="j" axis="0 inf 1"/>\n      <geom size="0.1"/>\n      <site name="ee"/>\n'),
     "joint 'j' has a non-finite axis [0.0, nan, 0.0]"),
    (body('      <joint name="j" range="nan 1"/>\n      <geom size="0.1"/>\n      <site name="ee"/>\n',
          before='  <compiler angle="radian" autolimits="true"/>\n'),
     "joint 'j' has a non-finite range [nan, 1.0]"),
    (body('      <joint name="j"/>\n      <geom size="0.1"/>\n      <site name="ee" pos="0 0 inf"/>\n'),
     "site 'ee' has a non-finite pos [0.0, 0.0, inf]"),
    (body(ONE_HINGE + '      <inertial pos="0 0 -inf" mass="1" diaginertia="1 1 1"/>\n'),
     "body 'b' has a non-finite inertial pos [0.0, 0.0, -inf]"),
    (body(ONE_HINGE, after='  <keyframe>\n    <key name="home" qpos="nan"/>\n  </keyframe>\n'),
     "keyframe 'home' has a non-finite qpos [nan]"),
    (body('      <joint name="j"/>\n      <geom size="0.1"/>\n'
          '      <body name="c" pos="1e308 1e308 0">\n        <site name="ee"/>\n      </body>\n',
          attrs='name="b" pos="1e308 1e308 0"'),
     "the end-effector pose or Jacobian at home is not finite (are some lengths or masses too large?)"),
])
def test_non_finite_model_is_refused_naming_the_element(tmp_path, text, message):
    """nan/inf that MuJoCo only warns about raise ModelError naming the body, joint, site or keyframe."""
    p = write(tmp_path, "arm.xml", text)
    assert load_error(ModelError, str(p)) == f"robot model {p}: {message}"


@pytest.mark.parametrize("data,message", [
    ("1 2", "custom numeric 'velocity_limits' has 2 values; the robot has 1 joint"),
    ("-1", "custom numeric 'velocity_limits' must be positive and finite, got [-1.0]"),
    ("0", "custom numeric 'velocity_limits' must be positive and finite, got [0.0]"),
    ("inf", "custom numeric 'velocity_limits' must be positive and finite, got [inf]"),
])
def test_bad_velocity_limits_are_refused(tmp_path, data, message):
    """A velocity_limits numeric of the wrong size, or not positive and finite, raises ModelError."""
    p = write(tmp_path, "arm.xml", body(ONE_HINGE, before=f'  <custom>\n    <numeric name="velocity_limits" data="{data}"/>\n  </custom>\n'))
    assert load_error(ModelError, str(p)) == f"robot model {p}: {message}"


def test_unsupported_joints_and_jointless_models_are_refused(tmp_path):
    """A ball joint, a free joint, or no joint at all raise ModelError saying so."""
    for kind in ("ball", "free"):
        p = write(tmp_path, f"{kind}.xml", body(f'      <joint name="j" type="{kind}"/>\n      <geom size="0.1"/>\n      <site name="ee"/>\n'))
        assert load_error(ModelError, str(p)) == (
            f"robot model {p} has ball or free joints; only hinge and slide joints are supported")
    p = write(tmp_path, "rigid.xml", body('      <geom size="0.1"/>\n      <site name="ee"/>\n'))
    assert load_error(ModelError, str(p)) == f"robot model {p} has no joints"


# --- the end-effector site ----------------------------------------------------------------------

def test_missing_ee_site_on_a_builtin_robot_lists_its_sites():
    """ee_site='flange' on panda raises UnknownNameError listing the sites, bodies and named geoms there are."""
    path = robots.robot.MODELS / "panda.xml"
    assert load_error(UnknownNameError, "panda", ee_site="flange") == f"unknown ee_site 'flange' in {path}; known: ee, link0, link0_rear, link1, link1_j2, link2, link2_j2, link3, link3_j4, link4, link4_j5, link5, link5_rib, link6, link6_j7, link7"


def test_missing_ee_site_in_a_user_file_lists_its_sites_and_the_closest(tmp_path):
    """A misspelt ee_site lists every named site, body and geom of the file and suggests the closest one."""
    p = write(tmp_path, "arm.xml", body('      <joint name="j"/>\n      <geom size="0.1"/>\n'
                                        '      <site name="tool"/>\n      <site name="camera"/>\n      <site/>\n'))
    assert load_error(UnknownNameError, str(p), ee_site="tol") == (
        f"unknown ee_site 'tol' in {p}; known: b, camera, tool; did you mean 'tool'?")
    assert load_error(UnknownNameError, str(p)) == f"unknown ee_site 'ee' in {p}; known: b, camera, tool"
    assert robots.load(str(p), ee_site="tool").ee_site == "tool"


# --- user files that are fine -------------------------------------------------------------------

TINY_URDF = """<?xml version="1.0"?>
<robot name="tiny">
  <link name="base"/>
  <link name="upper">
    <inertial><origin xyz="0.25 0 0"/><mass value="1"/>
      <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="fore">
    <inertial><origin xyz="0.2 0 0"/><mass value="1"/>
      <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="tool"/>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="fore"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="1" velocity="1"/></joint>
  <joint name="flange" type="fixed"><parent link="fore"/><child link="tool"/><origin xyz="0.4 0 0"/></joint>
</robot>
"""


@pytest.mark.parametrize("link,reach", [("tool", 0.4), ("fore", 0.0)])
def test_urdf_with_a_link_as_ee_site_loads_and_its_fk_is_the_closed_form(tmp_path, link, reach):
    """A URDF link named as ee_site gets a site at its origin; fk is the 2-link closed form (0.5 m, reach)."""
    p = write(tmp_path, "tiny.urdf", TINY_URDF)
    r = robots.load(str(p), ee_site=link)
    assert (r.name, r.dof, r.joint_names, r.ee_site) == ("tiny", 2, ("shoulder", "elbow"), link)
    np.testing.assert_array_equal(r.joint_limits, [[-2, 2], [-2.5, 2.5]])
    assert r.task_rows == (0, 1) and r.position_only
    kin = r.kinematics()
    rng = np.random.default_rng(5)
    for q in r.random_q(rng, 20):
        p_ee, _ = kin.fk(q)
        expect = (0.5 * np.cos(q[0]) + reach * np.cos(q[0] + q[1]),
                  0.5 * np.sin(q[0]) + reach * np.sin(q[0] + q[1]), 0.1)
        np.testing.assert_allclose(p_ee, expect, rtol=0, atol=1e-12)
        np.testing.assert_allclose(r.chain().fk(q)[0], p_ee, rtol=0, atol=1e-12)


def test_urdf_without_the_site_lists_its_links(tmp_path):
    """In a URDF, a missing ee_site lists the links (any of which would do), with the closest."""
    p = write(tmp_path, "tiny.urdf", TINY_URDF)
    assert load_error(UnknownNameError, str(p)) == f"unknown ee_site 'ee' in {p}; known: base, fore, tool, upper"
    assert load_error(UnknownNameError, str(p), ee_site="tol") == (
        f"unknown ee_site 'tol' in {p}; known: base, fore, tool, upper; did you mean 'tool'?")


def test_urdf_that_mujoco_rejects_gives_mujocos_message(tmp_path):
    """A URDF joint without a child link raises ModelError with MuJoCo's message and line."""
    p = write(tmp_path, "bad.urdf", '<robot name="r">\n  <link name="a"/>\n'
                                    '  <joint name="j" type="revolute"><parent link="a"/></joint>\n</robot>\n')
    assert load_error(ModelError, str(p)) == (
        f"cannot load robot model {p}: XML Error: missing element: 'child' Element 'joint', line 3")


@pytest.mark.parametrize("joints,rows", [
    ('<joint name="a" axis="0 0 1"/>', (0, 1)),                       # hinges about z: planar
    ('<joint name="a" axis="0 1 0"/>', (0, 1, 2)),                    # out of the plane: position only
])
def test_user_mjcf_loads_and_its_task_rows_are_guessed(tmp_path, joints, rows):
    """A user MJCF without task_rows loads (the name is the file's stem) and gets planar or position rows."""
    text = ("<mujoco>\n  <worldbody>\n    <body name='l1'>\n      " + joints + "\n"
            "      <geom type='capsule' size='0.05' fromto='0 0 0 1 0 0'/>\n"
            "      <body name='l2' pos='1 0 0'>\n        <joint name='b' axis='0 0 1'/>\n"
            "        <geom type='capsule' size='0.05' fromto='0 0 0 0.5 0 0'/>\n"
            "        <site name='ee' pos='0.5 0 0'/>\n      </body>\n    </body>\n  </worldbody>\n</mujoco>\n")
    r = robots.load(str(write(tmp_path, "two_link.xml", text)))
    assert (r.name, r.dof, r.task_rows, r.position_only) == ("two_link", 2, rows, True)
    assert robots.load(str(tmp_path / "two_link.xml"), task_rows=(0, 1, 2)).task_rows == (0, 1, 2)
    np.testing.assert_allclose(r.kinematics().fk(np.zeros(2))[0], (1.5, 0, 0), atol=1e-15)


def test_an_ee_site_that_no_joint_moves_is_refused(tmp_path):
    """A URDF's base link, or an MJCF site on the world body, as ee_site raises ModelError (J would be 0)."""
    p = write(tmp_path, "tiny.urdf", TINY_URDF)
    assert load_error(ModelError, str(p), ee_site="base") == (
        f"robot model {p}: no joint moves the end-effector site 'base' (it is fixed to body 'world')")
    p = write(tmp_path, "arm.xml", "<mujoco>\n  <worldbody>\n    <site name='ee'/>\n    <body name='b'>\n"
                                   "      <joint name='j'/>\n      <geom size='0.1'/>\n    </body>\n  </worldbody>\n</mujoco>\n")
    assert load_error(ModelError, str(p)) == (
        f"robot model {p}: no joint moves the end-effector site 'ee' (it is fixed to body 'world')")


def test_load_of_a_non_string_names_the_type_and_the_valid_names():
    """robots.load(None) / load(3) is a project InputError naming the bad value and the built-in names."""
    for bad, kind in ((None, "NoneType"), (3, "int")):
        with pytest.raises(robots.InputError) as err:
            robots.load(bad)
        assert str(err.value) == (f"robot must be a name or a path, got {bad!r} (a {kind}); "
                                  "known names: gen3, iiwa14, iiwa7, panda, planar2, planar3, scara, ur5e, ur5e-rail")



# --- joint ranges that MuJoCo would quietly drop ------------------------------------------------------------------

@pytest.mark.parametrize("rng,what", [
    ("3.05 -3.05", 'joint \'j\' has range="3.05 -3.05": the lower limit is above the upper one; write them in order '
                   "(MuJoCo would silently make the joint unlimited)"),
    ("0.5 0.5", "joint 'j' has range=\"0.5 0.5\": equal limits, so the joint cannot move; give its range, make it "
                "continuous, or lock it (lock = ['j'])"),
])
def test_an_mjcf_range_that_is_inverted_or_empty_is_refused(tmp_path, rng, what):
    """MuJoCo makes a joint with range="3.05 -3.05" unlimited without a word; the benchmark would then run an arm
    with a joint the file does not have, so the file is refused, naming the joint."""
    p = write(tmp_path, "arm.xml", body(ONE_HINGE.replace('name="j"', f'name="j" range="{rng}"')))
    assert load_error(ModelError, str(p)) == f"robot model {p}: {what}"


@pytest.mark.parametrize("limit,what", [
    ('lower="2" upper="-2"', "revolute joint 'elbow' has lower 2 and upper -2: the lower limit is above the upper "
                             "one; write them in order (MuJoCo would silently make the joint unlimited)"),
    ('lower="1" upper="1"', "revolute joint 'elbow' has lower 1 and upper 1: equal limits, so the joint cannot "
                            "move; give its range, make it continuous, or lock it (lock = ['elbow'])"),
    ("", "revolute joint 'elbow' has lower 0 and upper 0: equal limits, so the joint cannot move; give its range, "
         "make it continuous, or lock it (lock = ['elbow'])"),
])
def test_a_urdf_joint_with_inverted_or_equal_limits_is_refused_not_made_continuous(tmp_path, limit, what):
    """A revolute URDF joint whose lower limit is above, or equal to, its upper one (0 and 0 when the file gives
    neither) would load as a continuous joint with a note only in run.json: refused instead."""
    text = TINY_URDF.replace('<limit lower="-2.5" upper="2.5" effort="1" velocity="1"/>',
                             f'<limit {limit} effort="1" velocity="1"/>')
    p = write(tmp_path, "tiny.urdf", text)
    assert load_error(ModelError, str(p), ee_site="tool") == f"robot model {p}: {what}"
    r = robots.load(str(p), ee_site="tool", lock=["elbow"])  # locked, the joint's range does not matter
    assert r.joint_names == ("shoulder",)


def test_an_unlimited_mjcf_joint_and_a_continuous_urdf_joint_still_load(tmp_path):
    """No range (MuJoCo's 0 0), limited="false" with any range, and a URDF continuous joint: unlimited, as
    the file says."""
    for attrs in ("", 'limited="false" range="2 1"'):
        p = write(tmp_path, "arm.xml", body(ONE_HINGE.replace('name="j"', f'name="j" {attrs}')))
        assert robots.load(str(p)).continuous == (True,)
    text = TINY_URDF.replace('name="elbow" type="revolute"', 'name="elbow" type="continuous"')
    assert robots.load(str(write(tmp_path, "c.urdf", text)), ee_site="tool").continuous == (False, True)


# --- files that are no files: nothing blocks, nothing reads for ever -------------------------------------------

def _load_in_a_process(*args, **kwargs) -> tuple[int, str]:
    """robots.load(*args, **kwargs) in a fresh interpreter that must end within 60 s: (exit code, the error's
    type and message)."""
    import subprocess
    import sys

    code = ("import sys, robots\n"
            "try:\n"
            f"    robots.load(*{args!r}, **{kwargs!r})\n"
            "except Exception as e:\n"
            "    print(type(e).__name__ + ': ' + str(e)); sys.exit(3)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    return r.returncode, r.stdout.strip()


def test_a_fifo_included_by_an_mjcf_is_refused_not_waited_on(tmp_path):
    """<include file="inc.xml"/> where inc.xml is a FIFO (or a mesh file that is one): MuJoCo would block on it
    for ever; the loader names it at once."""
    import os

    os.mkfifo(tmp_path / "inc.xml")
    main = write(tmp_path, "arm.xml", body(ONE_HINGE, before='  <include file="inc.xml"/>\n'))
    code, out = _load_in_a_process(str(main))
    assert code == 3 and out == (f'ModelError: robot model {main}: the file of its <include file="inc.xml"> '
                                 f"({tmp_path / 'inc.xml'}) is a FIFO, not a regular file"), out
    os.mkfifo(tmp_path / "part.stl")
    mesh = write(tmp_path, "mesh.xml", body(ONE_HINGE, before='  <asset><mesh name="m" file="part.stl"/></asset>\n'))
    code, out = _load_in_a_process(str(mesh))
    assert code == 3 and "the file of its <mesh file=\"part.stl\">" in out and "is a FIFO" in out, out


@pytest.mark.parametrize("kind", ["fifo", "link-to-dev-zero", "link-loop", "dangling-link"])
def test_a_model_path_that_is_no_regular_file_says_what_it_is(tmp_path, kind):
    """A FIFO, a link to /dev/zero or a link loop is not "file not found", and none is read or waited on."""
    import os

    p = tmp_path / "arm.xml"
    if kind == "fifo":
        os.mkfifo(p)
        why = "is a FIFO, not a regular file"
    elif kind == "link-to-dev-zero":
        p.symlink_to("/dev/zero")
        why = "is a character device (through a symbolic link), not a regular file"
    elif kind == "link-loop":
        (tmp_path / "b.xml").symlink_to(p)
        p.symlink_to(tmp_path / "b.xml")
        why = "is a symbolic link loop"
    else:
        p.symlink_to(tmp_path / "gone.xml")
        why = f"is a symbolic link to {tmp_path / 'gone.xml'}, which does not exist"
    code, out = _load_in_a_process(str(p))
    assert (code, out) == (3, f"ModelError: robot model file {p} {why}")


def _chain_urdf(n: int) -> str:
    lines = ['<robot name="long">', '<link name="l0"/>']
    for i in range(1, n + 1):
        lines.append(f'<link name="l{i}"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" '
                     f'ixz="0" iyz="0"/></inertial></link>')
        lines.append(f'<joint name="j{i}" type="revolute"><parent link="l{i - 1}"/><child link="l{i}"/>'
                     f'<origin xyz="0.01 0 0"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" '
                     f'velocity="1"/></joint>')
    return "\n".join(lines + ["</robot>"])


def test_a_model_of_ten_thousand_links_is_refused_at_once(tmp_path):
    """MuJoCo's compile time grows about as the cube of a chain's length (10,000 links: half an hour without a
    line): refused in a second, naming the bound; replicated MJCF bodies count as often as they are made."""
    import time

    p = write(tmp_path, "long.urdf", _chain_urdf(10_000))
    t0 = time.monotonic()
    msg = load_error(ModelError, str(p), ee_site="l10000")
    assert time.monotonic() - t0 < 10
    assert msg == (f"robot model {p}: 10001 links; ikbench loads models of at most 500 (MuJoCo's compile time "
                   "grows as about the cube of a chain's length; a robot arm has tens)")
    rep = write(tmp_path, "rep.xml", "<mujoco>\n  <worldbody>\n    <body name=\"b\">\n" + ONE_HINGE +
                '      <replicate count="100"><replicate count="100"><body><geom size="0.01"/></body></replicate>'
                "</replicate>\n    </body>\n  </worldbody>\n</mujoco>\n")
    assert load_error(ModelError, str(rep)).startswith(f"robot model {rep}: 10001 bodies; ikbench loads models of "
                                                       f"at most 500")
    assert robots.load(str(write(tmp_path, "ok.urdf", _chain_urdf(50))), ee_site="l50").dof == 50
