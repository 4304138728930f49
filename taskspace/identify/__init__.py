"""Identification of an arm's kinematic parameters from joint angles and end-effector data.

The paper (section 3) identifies the link lengths from encoder angles and a
camera's end-point measurement by inverting eq. (9); this package generalises it:

* :func:`link_lengths`: planar chain, N samples, linear least squares (eq. 9-10);
* :func:`kinematics`: any serial URDF arm, nonlinear least squares on the joint
  placements, with identifiability analysis;
* :func:`dh`: the same for a Denavit–Hartenberg table (rows with Hayati's β,
  base and tool);
* :class:`OnlineLinkLengths`: recursive least squares inside the control loop;
* :class:`OnlineKinematics`: its any-arm counterpart (recursive Gauss–Newton);
* :func:`select_poses`: measurement configurations that maximise observability.

Every batch estimator returns a :class:`Fit` whose ``arm`` is a ready-to-use
:class:`~taskspace.Arm`.
"""

from .dh_fit import dh
from .fit import Fit
from .kinematic import kinematics
from .online import OnlineLinkLengths
from .online_kinematic import OnlineKinematics
from .planar import link_lengths, planar_arm
from .poses import identification_jacobian, observability_index, select_poses

__all__ = [
    "Fit",
    "OnlineKinematics",
    "OnlineLinkLengths",
    "dh",
    "identification_jacobian",
    "kinematics",
    "link_lengths",
    "observability_index",
    "planar_arm",
    "select_poses",
]
