"""taskspace: task-space control of any serial robot arm, built on Pinocchio.

Load an arm from URDF (:class:`Arm`), drive it through PMDC motors (:class:`DCMotor`,
:class:`Plant`), control the end effector with a task-space PID mapped to the joints by
J⁻¹, a (damped) pseudo-inverse or Jᵀ (:class:`TaskSpaceController`), identify its link
parameters (:mod:`taskspace.identify`) and simulate it (:func:`simulate`).
"""

from . import errors, gains, identify, plants, result_files, stability, trajectories
from ._version import __version__
from .arm import Arm
from .batch import BatchResults, simulate_batch
from .controller import TaskSpaceController
from .controller_base import Controller, Measurement
from .description.dh import DH
from .description.examples import available_examples
from .errors import *  # noqa: F403
from .mappings import (
    DampedLeastSquares,
    Inverse,
    Mapping,
    OperationalSpace,
    PseudoInverse,
    Transpose,
    make_mapping,
)
from .motor import DCMotor
from .nullspace import Posture
from .pid import PID
from .plant import Plant, PlantState
from .plants import PlantProtocol
from .provenance import rerun
from .recorder import Recorder, ReferenceStream
from .result import Result
from .sensors import Sensors
from .simulate import simulate
from .studies import (  # ts.paper, ts.compare: the paper's study, the mapping comparison
    compare,
    paper,
)
from .studies.sweep import RunSpec, SweepResult, sweep, sweep_grid  # ts.sweep is the function
from .trajectories import Reference, Trajectory
from .viewer import MeshcatViewer
from .viewer_base import Viewer
from .watchdog import Watchdog  # meshcat itself is imported only when a viewer is made

__all__ = [
    # classes
    "Arm",
    "BatchResults",
    "Controller",
    "DCMotor",
    "DH",
    "DampedLeastSquares",
    "Inverse",
    "Mapping",
    "Measurement",
    "MeshcatViewer",
    "PID",
    "Plant",
    "PlantProtocol",
    "PlantState",
    "Posture",
    "OperationalSpace",
    "PseudoInverse",
    "Recorder",
    "Reference",
    "ReferenceStream",
    "Result",
    "RunSpec",
    "Sensors",
    "SweepResult",
    "TaskSpaceController",
    "Trajectory",
    "Transpose",
    "Viewer",
    "Watchdog",
    # functions
    "available_examples",
    "make_mapping",
    "rerun",
    "simulate",
    "simulate_batch",
    "sweep",
    "sweep_grid",
    # submodules
    "compare",
    "errors",
    "gains",
    "identify",
    "paper",
    "plants",
    "result_files",
    "stability",
    "trajectories",
    # errors and warnings
    *errors.__all__,
    "__version__",
]
