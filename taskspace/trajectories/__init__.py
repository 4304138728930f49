"""Desired task-space trajectories: position, velocity and acceleration references.

Every trajectory is a :class:`Trajectory` with a task dimension ``dim`` and a
``duration`` (the time [s] from ``t = 0`` after which the reference stays constant,
``None`` if it never does). ``sample(t)`` returns a :class:`Reference`
``(x, xd, xdd)`` of ``(dim,)`` arrays; ``sample_many(ts)`` returns the same three
fields as ``(N, dim)`` arrays, vectorised, for plotting or for precomputing a whole
simulation grid. Before its start every trajectory holds its start point at rest
(except a :class:`Circle` without ramp, which is periodic for all ``t``); after
``duration`` it holds its end point, at rest.

- :class:`Fixed` — a constant target (regulation, ``xd = xdd = 0``).
- :class:`MinJerk` (alias :class:`Line`) — straight line, quintic min-jerk timing.
- :class:`Circle` — a circle in any plane, optional min-jerk ramp of the angular speed.
- :class:`Waypoints` — a C² quintic spline through timed points, at rest at both ends.
- :func:`paper_two_link` — the two-link study path of the paper (section 6), see there.
- :func:`as_trajectory` — turn a plain array into a :class:`Fixed` target, check ``dim``.

Pose tasks: a target or waypoint may be a 6-vector ``[p; log₃(R)]``, a ``pin.SE3`` or
a ``(position, rotation matrix | quaternion (x, y, z, w))`` pair (:func:`pose_vector`);
the orientation moves on SO(3) (geodesic for :class:`MinJerk`, a spline on SO(3) for
:class:`Waypoints`) and the angular ``xd``/``xdd`` are world-frame ω, ω̇ (see
:class:`Reference`).

Sampled values are read-only arrays for :class:`Fixed`; other trajectories return
fresh arrays on every call.

Modules: :mod:`.base` (Reference, Trajectory, Fixed, as_trajectory, min_jerk_profile),
:mod:`.shapes` (MinJerk, Circle), :mod:`.waypoints`, :mod:`.poses` (pose targets),
:mod:`.so3` (ω, ω̇ of rotation paths), :mod:`.paper` (the paper's two-link path).
"""

from __future__ import annotations

from .base import Fixed, Reference, Trajectory, as_trajectory, min_jerk_profile
from .paper import PaperTwoLink, paper_two_link, paper_two_link_start_q, two_link_ik
from .poses import is_pose, pose_vector
from .shapes import Circle, Line, MinJerk
from .waypoints import Waypoints

__all__ = [
    "Circle",
    "Fixed",
    "Line",
    "MinJerk",
    "PaperTwoLink",
    "Reference",
    "Trajectory",
    "Waypoints",
    "as_trajectory",
    "is_pose",
    "min_jerk_profile",
    "paper_two_link",
    "paper_two_link_start_q",
    "pose_vector",
    "two_link_ik",
]
