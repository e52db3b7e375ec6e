"""Unit-quaternion helpers of the control loop: re-exported from :mod:`ringrail.rotations`.

Single quaternions take its scalar path (about a microsecond a call). Kept so that
existing imports keep working; new code imports :mod:`ringrail.rotations`.
"""

from ringrail.rotations import quat_conj, quat_mul, quat_slerp, quat_to_rotvec
from ringrail.rotations import rotvec_to_quat as quat_from_rotvec

__all__ = ["quat_mul", "quat_conj", "quat_from_rotvec", "quat_to_rotvec", "quat_slerp"]
