"""Robot models and their kinematics: the ground every other part of ikbench stands on."""

from .chain import Chain, Link
from .errors import (IKBenchError, InputError, ModelError, PeerUnavailableError, RunError, SolverError,
                     UnknownNameError)
from .kinematics import Kinematics
from .robot import BUILTIN, Robot, RobotSpec, load, names
from .spatial import Pose, matrix_to_quat, pose_error, quat_to_matrix, rotation_angle, slerp, so3_exp, so3_log

__all__ = [
    "BUILTIN", "Chain", "IKBenchError", "InputError", "Kinematics", "Link", "ModelError", "PeerUnavailableError",
    "Pose", "Robot", "RobotSpec", "RunError", "SolverError", "UnknownNameError", "load", "matrix_to_quat", "names",
    "pose_error", "quat_to_matrix", "rotation_angle", "slerp", "so3_exp", "so3_log",
]
