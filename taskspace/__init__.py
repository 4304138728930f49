"""taskspace: task-space control of any serial robot arm, built on Pinocchio.

Load an arm from URDF (:class:`Arm`), drive it through PMDC motors (:class:`DCMotor`,
:class:`Plant`), control the end effector with a task-space PID mapped to the joints by
J⁻¹, a (damped) pseudo-inverse or Jᵀ (:class:`TaskSpaceController`), identify its link
parameters (:mod:`taskspace.identify`) and simulate it (:func:`simulate`).
"""

from . import (  # submodules: the paper's study, the mapping comparison, gains, ...
    compare,
    errors,
    gains,
    identify,
    paper,
    stability,
    trajectories,
)
from .arm import Arm
from .controller import TaskSpaceController
from .controller_base import Controller, Measurement
from .dh import DH
from .errors import *  # noqa: F403
from .examples import available_examples
from .mappings import DampedLeastSquares, Inverse, Mapping, PseudoInverse, Transpose, make_mapping
from .motor import DCMotor
from .pid import PID
from .plant import Plant, PlantState
from .result import Result
from .sensors import Sensors
from .simulate import simulate
from .sweep import RunSpec, SweepResult, sweep, sweep_grid  # ts.sweep is the function
from .trajectories import Reference, Trajectory
from .viewer import MeshcatViewer  # meshcat itself is imported only when a viewer is made

__version__ = "0.1.0"

__all__ = [
    "compare",
    "paper",
    "RunSpec",
    "SweepResult",
    "sweep",
    "sweep_grid",
    "DH",
    "identify",
    "Controller",
    "DCMotor",
    "Measurement",
    "MeshcatViewer",
    "Plant",
    "PlantState",
    "Result",
    "Sensors",
    "simulate",
    "PID",
    "DampedLeastSquares",
    "Inverse",
    "Mapping",
    "PseudoInverse",
    "TaskSpaceController",
    "Transpose",
    "gains",
    "make_mapping",
    "stability",
    "Arm",
    "Reference",
    "Trajectory",
    "__version__",
    "available_examples",
    "errors",
    "trajectories",
    *errors.__all__,
]
