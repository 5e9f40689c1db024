"""Models written the way MuJoCo Menagerie writes its arms, built from the built-in arms for the tests.

Menagerie's arms (franka_emika_panda, universal_robots_ur5e, kuka_iiwa_14) drive their joints with
``general`` actuators that are position servos: ``biastype="affine"``, ``gainprm="kp"``,
``biasprm="0 -kp -kv"``, a ``forcerange`` and the ``implicitfast`` integrator; the Panda's end effector
is a body (``hand``) without a site, its fingers are two slides coupled by a fixed tendon with an
equality constraint, driven by one actuator on the tendon; the file a user opens is ``scene.xml``,
which includes the arm and adds a floor. The gains and force limits below are Menagerie's (the UR5e's
and the Panda's), and so are the joints' armature (0.1) and damping; the iiwa's gains are of the same
kind.
"""

from __future__ import annotations

import re
from pathlib import Path

import robots

# Per joint: (kp [N m/rad], kv [N m s/rad], force limit [N m]).
GAINS = {
    "panda": [(4500, 450, 87)] * 2 + [(3500, 350, 87)] * 2 + [(2000, 200, 12)] * 3,
    "ur5e": [(2000, 400, 150)] * 3 + [(500, 100, 28)] * 3,
    "iiwa14": [(2000, 200, 176)] * 2 + [(2000, 200, 110)] * 2 + [(800, 80, 40)] * 3,
    "iiwa7": [(2000, 200, 176)] * 2 + [(2000, 200, 110)] * 2 + [(800, 80, 40)] * 3,
}

HAND = """                  <body name="hand" pos="0 0 0.107" quat="0.9238795 0 0 -0.3826834">
                    <inertial pos="0 0 0.03" mass="0.73" diaginertia="0.001 0.0025 0.0017"/>
                    <geom type="box" size="0.02 0.1 0.03" pos="0 0 0.03" rgba="0.9 0.9 0.9 1"/>
                    <body name="left_finger" pos="0 0 0.0584">
                      <inertial pos="0 0 0" mass="0.015" diaginertia="2.4e-06 2.4e-06 5e-07"/>
                      <joint name="finger_joint1" type="slide" axis="0 1 0" range="0 0.04" damping="100" armature="0"/>
                      <geom type="box" size="0.008 0.004 0.02" pos="0 0.01 0.02"/>
                    </body>
                    <body name="right_finger" pos="0 0 0.0584" quat="0 0 0 1">
                      <inertial pos="0 0 0" mass="0.015" diaginertia="2.4e-06 2.4e-06 5e-07"/>
                      <joint name="finger_joint2" type="slide" axis="0 1 0" range="0 0.04" damping="100" armature="0"/>
                      <geom type="box" size="0.008 0.004 0.02" pos="0 0.01 0.02"/>
                    </body>
                  </body>
"""

GRIPPER = """  <tendon>
    <fixed name="split">
      <joint joint="finger_joint1" coef="0.5"/>
      <joint joint="finger_joint2" coef="0.5"/>
    </fixed>
  </tendon>
  <equality>
    <joint joint1="finger_joint1" joint2="finger_joint2" solimp="0.95 0.99 0.001" solref="0.005 1"/>
  </equality>
"""

SENSORS = """  <sensor>
    <jointpos name="finger_pos" joint="finger_joint1"/>
    <tendonpos name="split_pos" tendon="split"/>
    <actuatorfrc name="gripper_force" actuator="actuator8"/>
    <jointpos name="joint1_pos" joint="joint1"/>
  </sensor>
"""


def actuators(name: str, gains=None, *, forcerange: bool = True) -> str:
    """The ``<actuator>`` block of a built-in arm, with Menagerie's general position servos."""
    r = robots.load(name)
    gains = gains or GAINS[name]
    lines = ["  <actuator>"]
    for k, (joint, (lo, hi)) in enumerate(zip(r.joint_names, r.joint_limits)):
        kp, kv, f = gains[k]
        fr = f' forcerange="{-f} {f}"' if forcerange else ""
        lines.append(f'    <general name="actuator{k + 1}" joint="{joint}" gaintype="fixed" biastype="affine" '
                     f'gainprm="{kp}" biasprm="0 -{kp} -{kv}"{fr} ctrlrange="{float(lo)!r} {float(hi)!r}"/>')
    return "\n".join(lines)


def arm_xml(name: str, *, integrator: str = "implicitfast", gains=None, forcerange: bool = True,
            model: str | None = None, armature: float = 0.1, damping: float = 1.0) -> str:
    """A built-in arm's MJCF with Menagerie-style actuators and joints (Menagerie's Panda: armature 0.1,
    damping 1 on every joint), its keyframe's ctrl dropped."""
    xml = (robots.robot.MODELS / f"{name}.xml").read_text()
    xml = re.sub(r'damping="[^"]*" armature="[^"]*"', f'damping="{damping}" armature="{armature}"', xml)
    xml = re.sub(r"  <actuator>.*?</actuator>", actuators(name, gains, forcerange=forcerange) + "\n  </actuator>",
                 xml, flags=re.S)
    xml = re.sub(r' ctrl="[^"]*"', "", xml)
    opt = f' integrator="{integrator}"' if integrator else ""
    xml, n = re.subn(r'<option timestep="0.002" gravity="0 0 -9.81"', f'<option timestep="0.002" gravity="0 0 -9.81"{opt}',
                     xml, count=1)
    assert n == 1, f"{name}.xml has no <option> to set the integrator on"
    return xml.replace(f'<mujoco model="{name}">', f'<mujoco model="{model or name}">')


def write_arm(folder: Path, name: str, file: str | None = None, **kw) -> Path:
    """Write :func:`arm_xml` to ``folder/file`` (default ``<name>_menagerie.xml``)."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / (file or f"{name}_menagerie.xml")
    path.write_text(arm_xml(name, **kw))
    return path


def write_panda_scene(folder: Path) -> Path:
    """Menagerie's layout of the Panda: ``panda.xml`` (its hand a body without a site, the fingers coupled
    by a tendon and an equality, an actuator on the tendon, sensors on both) and ``scene.xml`` (model
    "panda scene") that includes it and adds a floor. Returns the scene's path."""
    folder.mkdir(parents=True, exist_ok=True)
    xml = arm_xml("panda")
    xml = re.sub(r'\s*<site name="ee"[^>]*/>', "", xml)
    xml = re.sub(r'( *<geom name="link7"[^>]*/>\n)', lambda m: m.group(1) + HAND, xml, count=1)
    assert 'name="hand"' in xml
    xml = xml.replace("  <actuator>", GRIPPER + "  <actuator>")
    xml = xml.replace("  </actuator>", '    <general name="actuator8" tendon="split" forcerange="-100 100" '
                      'ctrlrange="0 255" gainprm="0.01568627451" biasprm="0 -100 -10"/>\n  </actuator>\n' + SENSORS)
    xml = re.sub(r'<key name="home" qpos="([^"]*)"', lambda m: f'<key name="home" qpos="{m.group(1)} 0.04 0.04"', xml)
    (folder / "panda.xml").write_text(xml)
    scene = folder / "scene.xml"
    scene.write_text('<mujoco model="panda scene">\n  <include file="panda.xml"/>\n  <worldbody>\n'
                     '    <light pos="0 0 1.5" dir="0 0 -1" directional="true"/>\n'
                     '    <geom name="floor" size="0 0 0.05" type="plane" rgba="0.6 0.6 0.6 1"/>\n'
                     '  </worldbody>\n</mujoco>\n')
    return scene
