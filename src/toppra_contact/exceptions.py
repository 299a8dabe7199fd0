"""Exceptions of toppra-contact.

Every error the package raises on purpose derives from :class:`ToppraContactError`,
so that a caller (and the command line) can tell a mistake in the input, which
deserves a one-line message, from a bug, which deserves a traceback.
"""


class ToppraContactError(Exception):
    """Base class of every error raised by toppra-contact."""


class TaskError(ToppraContactError):
    """The task description is malformed: bad TOML, a missing or unknown key, a bad value."""


class RobotError(ToppraContactError):
    """The robot cannot be loaded, or a named frame does not exist."""


class GeometryError(ToppraContactError):
    """The geometric path cannot be built as asked (points, surface, direction)."""


class KinematicsError(ToppraContactError):
    """The joint path Q(s) = H^-1(P(s)) cannot be computed (unreachable, singular)."""


class DynamicsError(ToppraContactError):
    """The limits cannot be met anywhere along part of the path (e.g. the force is too large)."""


class SolverError(ToppraContactError):
    """TOPP-RA could not parameterize the path, or a solver setting is out of range."""


class SimulationDiverged(SolverError):
    """A simulation whose state overflowed (RK4) or went NaN or huge (MuJoCo) during the integration.

    Not bad input: a run that failed, by the plan (a model error that throws the arm) or by the
    integrator (steps too long), which ``verify``'s step check tells apart. Attributes: ``t`` (s, the
    start of the interval or step it diverged in), ``where`` (a short phrase: in free flight, the joint
    velocity NaN), ``settings`` (the run's integrator or engine settings, as its report gives them).
    """

    def __init__(self, message: str, t: float, where: str, settings: dict | None = None) -> None:
        super().__init__(message)
        self.t, self.where, self.settings = float(t), where, dict(settings or {})

    def __reduce__(self):  # pickles with its attributes (a worker's error reaches the client whole)
        return type(self), (str(self), self.t, self.where, self.settings)


class ExportError(ToppraContactError):
    """A plan cannot be evaluated or written as asked: a time outside [0, tf], an unknown file format, a bad rate."""


class TrajectoryError(ToppraContactError):
    """A trajectory file cannot be checked: unreadable, no q columns, not at a uniform rate, other joints than the robot's."""


class BatchError(ToppraContactError):
    """Many plans cannot be run: Dask missing or its scheduler unreachable, the worker processes broken."""


class OutputError(ExportError):
    """An output cannot be written as asked: it would replace a file the run reads, two outputs name one
    file, a suffix the option does not write, an output folder that is a file, a folder another run holds."""
