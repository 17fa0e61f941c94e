"""ffplanner: feed-forward control of underactuated multibody systems by direct
transcription of the servo-constrained optimal-control problem (Bastos, Seifried &
Brüls 2013), generalized-α time discretization and SQP."""

from __future__ import annotations

from ffplanner.analysis.accuracy import AccuracyOptions
from ffplanner.analysis.accuracy_report import AccuracyReport
from ffplanner.errors import (
    ConfigError,
    FFPlannerError,
    ModelError,
    SolverError,
    UnknownNameError,
    UnreachablePathError,
)
from ffplanner.model.spec import Output, PassiveJoint
from ffplanner.model.system import System
from ffplanner.planner import build, plan
from ffplanner.problem.objectives import ControlEffort, Objective, PassiveMotion
from ffplanner.problem.paths import Arc, Hold, Horizon, Line, PathShape, Quintic, Reference, Septic, TimeLaw
from ffplanner.problem.task import Problem, Task, load_task
from ffplanner.run.result import Result, write_run
from ffplanner.solvers.sqp import Iteration, SQPOptions, SQPResult, Status, solve
from ffplanner.transcription.nlp import NLP, TranscriptionOptions, transcribe
from ffplanner.transcription.scheme import GeneralizedAlpha
from ffplanner.transcription.warm import WarmStart

__version__ = "0.1.0"

__all__ = [
    "NLP",
    "AccuracyOptions",
    "AccuracyReport",
    "Arc",
    "ConfigError",
    "ControlEffort",
    "FFPlannerError",
    "GeneralizedAlpha",
    "Hold",
    "Horizon",
    "Iteration",
    "Line",
    "ModelError",
    "Objective",
    "Output",
    "PassiveJoint",
    "PassiveMotion",
    "PathShape",
    "Problem",
    "Quintic",
    "Reference",
    "Result",
    "SQPOptions",
    "SQPResult",
    "Septic",
    "SolverError",
    "Status",
    "System",
    "Task",
    "TimeLaw",
    "TranscriptionOptions",
    "UnknownNameError",
    "UnreachablePathError",
    "WarmStart",
    "__version__",
    "build",
    "load_task",
    "plan",
    "solve",
    "transcribe",
    "write_run",
]
