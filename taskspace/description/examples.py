"""Robots shipped by example-robot-data, by name.

example-robot-data ships URDFs only (no Python loader), under the cmeel prefix's
``share/example-robot-data/robots``. Their mesh paths read
``package://example-robot-data/robots/...``, so the package directory to
resolve them is that prefix's ``share`` folder.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import NamedTuple

from ..errors import ExampleNotFoundError


class ExampleRobot(NamedTuple):
    """An example-robot-data arm: URDF path below ``robots/`` and default end effector.

    ``tip``, when given, is the default end effector's offset [m] in frame ``ee``: for
    URDFs whose last link has no frame at its far end.
    """

    urdf: str
    ee: str
    description: str
    tip: tuple[float, float, float] | None = None

    @property
    def ee_label(self) -> str:
        """The default end effector in words: ``ee``, or ``tip, 0.2095 m beyond link2``."""
        if self.tip is None:
            return self.ee
        return f"tip, {sum(c * c for c in self.tip) ** 0.5:g} m beyond {self.ee}"


# The double pendulum's link2 frame sits on joint 2's axis; its mesh (link2.stl) ends at
# z = 0.22 m in that frame, with an end cap of radius 0.0105 m: the tip is its centre.
_PENDULUM_TIP = (0.0, 0.0, 0.2095)

EXAMPLES: dict[str, ExampleRobot] = {
    "ur3": ExampleRobot(
        "ur_description/urdf/ur3_robot.urdf", "tool0", "Universal Robots UR3, 6 DOF"
    ),
    "ur5": ExampleRobot(
        "ur_description/urdf/ur5_robot.urdf", "tool0", "Universal Robots UR5, 6 DOF"
    ),
    "ur10": ExampleRobot(
        "ur_description/urdf/ur10_robot.urdf", "tool0", "Universal Robots UR10, 6 DOF"
    ),
    "panda": ExampleRobot(
        "panda_description/urdf/panda.urdf",
        "panda_hand",
        "Franka Emika Panda, 7 DOF (fingers locked)",
    ),
    "so101": ExampleRobot(
        "so_arm_description/urdf/so101.urdf", "gripper_frame_link", "SO-101 arm, 5 DOF (jaw locked)"
    ),
    "double_pendulum": ExampleRobot(
        "double_pendulum_description/urdf/double_pendulum.urdf",
        "link2",
        "planar double pendulum",
        _PENDULUM_TIP,
    ),
    "double_pendulum_continuous": ExampleRobot(
        "double_pendulum_description/urdf/double_pendulum_continuous.urdf",
        "link2",
        "double pendulum with continuous joints (nq = 4, nv = 2)",
        _PENDULUM_TIP,
    ),
    "z1": ExampleRobot("z1_description/urdf/z1.urdf", "link06", "Unitree Z1, 6 DOF"),
    "xarm7": ExampleRobot("xarm_description/urdf/xarm7.urdf", "link_eef", "UFACTORY xArm7, 7 DOF"),
}


def available_examples() -> list[str]:
    """Names accepted by :meth:`taskspace.Arm.from_example`, sorted."""
    return sorted(EXAMPLES)


def robots_dir() -> Path:
    """The ``share/example-robot-data/robots`` folder of the installed example-robot-data."""
    candidates = [
        Path(p) / "cmeel.prefix" / "share" / "example-robot-data" / "robots" for p in sys.path
    ]
    try:
        import cmeel  # type: ignore[import-not-found]

        candidates.insert(
            0,
            Path(cmeel.__file__).parent.parent
            / "cmeel.prefix"
            / "share"
            / "example-robot-data"
            / "robots",
        )
    except ImportError:
        pass
    for path in candidates:
        if path.is_dir():
            return path
    raise ExampleNotFoundError(
        "example-robot-data is not installed (no cmeel.prefix/share/example-robot-data/robots "
        "on sys.path); install it with `pip install example-robot-data`"
    )


def example_urdf(name: str) -> tuple[Path, str, list[str]]:
    """Return (URDF path, default end-effector frame, package dirs) of an example robot."""
    key = name.lower()
    if key not in EXAMPLES:
        raise ExampleNotFoundError(
            f"unknown example robot {name!r}; available: {', '.join(available_examples())}"
        )
    root = robots_dir()
    entry = EXAMPLES[key]
    path = root / entry.urdf
    if not path.is_file():
        raise ExampleNotFoundError(
            f"example robot {name!r} is listed but its URDF {path} is missing from this "
            "example-robot-data installation; reinstall it with `pip install -U example-robot-data`"
        )
    # package://example-robot-data/robots/... resolves against <prefix>/share
    return path, entry.ee, [str(root.parent.parent)]
