"""The zoo: published arms found among the installed robot-description packages.

Each :class:`ZooArm` names a model file inside a package (a URDF or an MJCF, as the package ships
it), the end effector (a link, a body or a site of that file, as its documentation gives it), the
joints to lock besides those off the end effector's chain (a mobile base, a torso the arm is usually
run without), and the package's SRDF for that robot where it has one (recorded for collision
checking; :attr:`ZooArm.srdf`). :func:`found` returns those whose package is installed, in the
order of :data:`ARMS`; ``ikbench run --robots zoo`` runs them. docs/zoo.md lists every arm with its
source, and ``pip install 'ikbench[zoo]'`` installs the packages that install together.

No file is downloaded: a package that is not installed contributes nothing (:func:`missing` says
which). The packages are located without importing them (robosuite's import pulls in its own solvers).
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

ERD = ("example-robot-data", "cmeel.prefix/share/example-robot-data/robots")
RTB = ("rtb-data", "rtbdata/xacro")
PYBULLET = ("pybullet", "pybullet_data")
ROBOSUITE = ("robosuite", "robosuite/models/assets/robots")
GYM_ROBOTICS = ("gymnasium-robotics", "gymnasium_robotics/envs/assets")


@dataclass(frozen=True)
class ZooArm:
    """One published arm of an installed description package.

    Attributes:
        label: its name in the CSVs (``zoo/<name>``, the package's short name in it).
        title: what it is (maker, model, DoF as run).
        package: the distribution that ships it, and the folder inside site-packages that holds its files.
        file: the model file, relative to that folder.
        ee: the end-effector link (URDF), body or site (MJCF).
        lock: joints locked besides those off the chain (a mobile base, a torso).
        srdf: the package's SRDF of the robot, relative to the same folder; "" where there is none.
        source: where the model comes from, as its package says.
        geometry: keep the file's geometry (None: robots.load's default); False for the robosuite arms,
            whose meshes take seconds to load and which the kinematics and their explicit inertias do
            not need.
    """

    label: str
    title: str
    package: tuple[str, str]
    file: str
    ee: str
    lock: tuple[str, ...] = ()
    srdf: str = ""
    source: str = ""
    home: dict | None = field(default=None, compare=False)
    geometry: bool | None = None

    def root(self) -> Path | None:
        """The package's folder of files, or None when the package is not installed."""
        return package_root(self.package)

    @property
    def path(self) -> Path | None:
        root = self.root()
        return None if root is None else root / self.file

    @property
    def srdf_path(self) -> Path | None:
        root = self.root()
        return None if root is None or not self.srdf else root / self.srdf

    def lock_list(self) -> list[str] | None:
        return list(self.lock) or None


def package_root(package: tuple[str, str]) -> Path | None:
    """The folder ``package[1]`` of distribution ``package[0]``, found without importing it; None when it
    is not installed (or the folder is not there)."""
    dist, folder = package
    try:
        d = metadata.distribution(dist)
    except metadata.PackageNotFoundError:
        return None
    p = Path(d.locate_file(folder))
    if p.is_dir():
        return p
    top = folder.split("/")[0]
    spec = importlib.util.find_spec(top) if "." not in top else None
    if spec is not None and spec.submodule_search_locations:
        p = Path(next(iter(spec.submodule_search_locations))).parent / folder
        if p.is_dir():
            return p
    return None


ARMS: tuple[ZooArm, ...] = (
    # example-robot-data (URDFs with SRDFs; Gepetto's collection for pinocchio and crocoddyl)
    ZooArm("zoo/ur3", "Universal Robots UR3, 6 DoF", ERD, "ur_description/urdf/ur3_robot.urdf", "tool0",
           source="example-robot-data ur_description (ROS-Industrial universal_robot)"),
    ZooArm("zoo/ur5", "Universal Robots UR5, 6 DoF", ERD, "ur_description/urdf/ur5_robot.urdf", "tool0",
           srdf="ur_description/srdf/ur5.srdf", source="example-robot-data ur_description"),
    ZooArm("zoo/ur10", "Universal Robots UR10, 6 DoF", ERD, "ur_description/urdf/ur10_robot.urdf", "tool0",
           source="example-robot-data ur_description"),
    ZooArm("zoo/panda", "Franka Emika Panda, 7 DoF (fingers locked), hand TCP", ERD,
           "panda_description/urdf/panda.urdf", "panda_hand_tcp", srdf="panda_description/srdf/panda.srdf",
           source="example-robot-data panda_description (franka_ros)"),
    ZooArm("zoo/kinova-jaco2", "Kinova Jaco2 j2s6s200, 6 DoF", ERD, "kinova_description/robots/kinova.urdf",
           "j2s6s200_end_effector", srdf="kinova_description/srdf/kinova.srdf",
           source="example-robot-data kinova_description (kinova-ros)"),
    ZooArm("zoo/z1", "Unitree Z1, 6 DoF (gripper locked)", ERD, "z1_description/urdf/z1.urdf", "gripperStator",
           srdf="z1_description/srdf/z1.srdf", source="example-robot-data z1_description (unitree_ros)"),
    ZooArm("zoo/xarm7", "UFACTORY xArm7, 7 DoF", ERD, "xarm_description/urdf/xarm7.urdf", "link_eef",
           srdf="xarm_description/srdf/xarm7.srdf", source="example-robot-data xarm_description (xarm_ros)"),
    ZooArm("zoo/so100", "The Robot Studio SO-100, 5 DoF (jaw locked)", ERD, "so_arm_description/urdf/so100.urdf",
           "gripper", source="example-robot-data so_arm_description (SO-ARM100)"),
    ZooArm("zoo/baxter-left", "Rethink Baxter, left arm, 7 DoF", ERD, "baxter_description/urdf/baxter.urdf",
           "left_hand_link", srdf="baxter_description/srdf/baxter_manipulation.srdf",
           source="example-robot-data baxter_description (baxter_common)"),
    ZooArm("zoo/talos-left-arm", "PAL TALOS, left arm from the shoulder's second joint, 6 DoF", ERD, "talos_data/robots/talos_left_arm.urdf",
           "arm_left_7_link", srdf="talos_data/srdf/talos.srdf", source="example-robot-data talos_data"),
    ZooArm("zoo/tiago", "PAL TIAGo, torso lift and arm, 8 DoF (base locked)", ERD,
           "tiago_description/robots/tiago_no_hand.urdf", "arm_tool_link", source="example-robot-data tiago_description"),
    ZooArm("zoo/pr2-right", "Willow Garage PR2, torso lift and right arm, 8 DoF (base locked)", ERD,
           "pr2_description/urdf/pr2.urdf", "r_wrist_roll_link", srdf="pr2_description/srdf/pr2.srdf",
           source="example-robot-data pr2_description"),
    # rtb-data (the Robotics Toolbox's URDFs: ROS-Industrial's KUKA and ABB, the Puma 560)
    ZooArm("zoo/kr16", "KUKA KR 16-2, 6 DoF", RTB, "kuka_description/kuka_kr16/urdf/kr16_2.urdf", "tool0",
           source="rtb-data kuka_description (ROS-Industrial kuka_experimental)"),
    ZooArm("zoo/kr120", "KUKA KR 120 R2500 pro, 6 DoF", RTB, "kuka_description/kuka_kr120/urdf/kr120r2500pro.urdf",
           "tool0", source="rtb-data kuka_description (ROS-Industrial kuka_experimental)"),
    ZooArm("zoo/kr210", "KUKA KR 210 L150, 6 DoF", RTB, "kuka_description/kuka_kr210/urdf/kr210l150.urdf", "tool0",
           source="rtb-data kuka_description (ROS-Industrial kuka_experimental)"),
    ZooArm("zoo/lbr-iiwa14", "KUKA LBR iiwa 14 R820, 7 DoF", RTB,
           "kuka_description/kuka_lbr_iiwa/urdf/lbr_iiwa_14_r820.urdf", "tool0",
           source="rtb-data kuka_description (ROS-Industrial kuka_experimental)"),
    ZooArm("zoo/irb140", "ABB IRB 140, 6 DoF", RTB, "abb_irb140_description/urdf/irb140.urdf", "tool0",
           source="rtb-data abb_irb140_description (ROS-Industrial abb)"),
    ZooArm("zoo/puma560", "Unimation Puma 560, 6 DoF", RTB, "unimation_puma560_description/urdf/puma560_robot.urdf",
           "link7", source="rtb-data unimation_puma560_description"),
    # pybullet_data (pybullet's examples)
    ZooArm("zoo/pybullet-iiwa", "KUKA LBR iiwa 14 R820 of pybullet_data, 7 DoF", PYBULLET, "kuka_iiwa/model.urdf",
           "lbr_iiwa_link_7", source="pybullet_data kuka_iiwa"),
    ZooArm("zoo/pybullet-panda", "Franka Emika Panda of pybullet_data, 7 DoF (fingers locked)", PYBULLET,
           "franka_panda/panda.urdf", "panda_hand", source="pybullet_data franka_panda"),
    # robosuite (MJCF arms with torque motors: dynamic mode drives them with ikbench's servo)
    ZooArm("zoo/robosuite-panda", "Franka Emika Panda of robosuite (MJCF), 7 DoF", ROBOSUITE, "panda/robot.xml",
           "right_hand", source="robosuite models/assets/robots/panda",
           geometry=False),
    ZooArm("zoo/robosuite-iiwa", "KUKA LBR iiwa of robosuite (MJCF), 7 DoF", ROBOSUITE, "iiwa/robot.xml", "right_hand",
           source="robosuite models/assets/robots/iiwa",
           geometry=False),
    ZooArm("zoo/robosuite-jaco", "Kinova Jaco j2s7s300 of robosuite (MJCF), 7 DoF", ROBOSUITE, "jaco/robot.xml",
           "right_hand", source="robosuite models/assets/robots/jaco",
           geometry=False),
    ZooArm("zoo/robosuite-kinova3", "Kinova Gen3 of robosuite (MJCF), 7 DoF", ROBOSUITE, "kinova3/robot.xml",
           "right_hand", source="robosuite models/assets/robots/kinova3",
           geometry=False),
    ZooArm("zoo/robosuite-sawyer", "Rethink Sawyer of robosuite (MJCF), 7 DoF", ROBOSUITE, "sawyer/robot.xml",
           "right_hand", source="robosuite models/assets/robots/sawyer",
           geometry=False),
    ZooArm("zoo/robosuite-ur5e", "Universal Robots UR5e of robosuite (MJCF), 6 DoF", ROBOSUITE, "ur5e/robot.xml",
           "right_hand", source="robosuite models/assets/robots/ur5e",
           geometry=False),
    ZooArm("zoo/robosuite-xarm7", "UFACTORY xArm7 of robosuite (MJCF), 7 DoF", ROBOSUITE, "xarm7/robot.xml",
           "right_hand", source="robosuite models/assets/robots/xarm7",
           geometry=False),
    # gymnasium-robotics (the Fetch tasks' MJCF)
    ZooArm("zoo/fetch", "Fetch Robotics Fetch, torso lift and arm, 8 DoF (base slides locked)", GYM_ROBOTICS,
           "fetch/reach.xml", "robot0:grip", lock=("robot0:slide0", "robot0:slide1", "robot0:slide2"),
           source="gymnasium-robotics envs/assets/fetch (FetchReach)"),
)


def found() -> list[ZooArm]:
    """The arms of :data:`ARMS` whose package (and model file) is installed, in order."""
    return [a for a in ARMS if a.path is not None and a.path.is_file()]


def missing() -> dict[str, list[str]]:
    """Distribution name -> the labels of its arms, for the packages that are not installed."""
    out: dict[str, list[str]] = {}
    for a in ARMS:
        if a.path is None or not a.path.is_file():
            out.setdefault(a.package[0], []).append(a.label)
    return out
