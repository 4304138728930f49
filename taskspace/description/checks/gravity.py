"""The ``<gravity xyz="..."/>`` hint of taskspace URDFs, read from the parsed tree.

Only a ``<gravity>`` element directly under ``<robot>`` is a hint (Gazebo's
``<gazebo><gravity>true</gravity></gazebo>`` is not); a commented-out hint is a comment.
"""

from __future__ import annotations

import numpy as np

from ._problems import Problems
from .text import parse
from .values import NUMBER

MAX_GRAVITY = 1000.0
"""Largest gravity hint accepted [m/s²] (about 100 g; Earth's is 9.81, the Sun's 274)."""


def gravity_hint(text: str, source: str) -> np.ndarray | None:
    """The gravity vector g [m/s²] the URDF's ``<gravity xyz="gx gy gz"/>`` hint asks for.

    Parameters
    ----------
    text :
        The URDF document (already passed by
        :func:`~taskspace.description.checks.check_urdf_text`).
    source :
        File path or label used in messages.

    Returns
    -------
    numpy.ndarray or None
        g, shape (3,), or None when the robot has no hint.

    Raises
    ------
    UrdfError
        A hint without ``xyz=``, with other than 3 plain finite numbers, or with
        ‖g‖ > :data:`MAX_GRAVITY`.

    Warns
    -----
    UrdfWarning
        Several hints: the first is used.
    """
    hints = parse(text, source).root.findall("gravity")
    if not hints:
        return None
    problems = Problems(source)
    raw = hints[0].get("xyz")
    parts = (raw or "").split()
    g = None
    if raw is None:
        problems.errors.append('<gravity> has no xyz= attribute; write <gravity xyz="0 0 -9.81"/>')
    elif len(parts) != 3 or not all(NUMBER.match(p) for p in parts):
        problems.errors.append(f"<gravity xyz={raw!r}> must be 3 plain numbers [m/s²]")
    else:
        g = np.array([float(p) for p in parts])
        norm = float(np.linalg.norm(g))
        if not norm <= MAX_GRAVITY:  # also catches 1e999 = inf
            problems.errors.append(
                f"<gravity xyz={raw!r}>: |g| = {norm:.3g} m/s² is beyond the "
                f"{MAX_GRAVITY:g} m/s² limit (taskspace.description.checks.gravity.MAX_GRAVITY;"
                " Earth's gravity is 9.81 m/s²); the unit is m/s²"
            )
    if len(hints) > 1:
        others = ", ".join(repr(h.get("xyz")) for h in hints[1:])
        problems.warnings.append(
            f"{len(hints)} <gravity> hints; the first, xyz={raw!r}, is used and {others} "
            "ignored: keep one"
        )
    problems.finish()
    return g
