"""What a plan's helpers see of it: the TOPP-RA instances behind it and the plan's interface, :class:`Plan`.

:class:`~toppra_contact.planning.trajectory.ContourPlan` delegates its methods down to the modules
that evaluate it (:mod:`.samples`, :mod:`.rates`, :mod:`.summary`, :mod:`.export`,
:mod:`.animation`); they take any :class:`Plan`, so that none of them imports the plan's own module
and the data flows one way: this module, then the helpers, then ``trajectory.py``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

if TYPE_CHECKING:  # annotations only: earlier stages
    from ..constraints.forces import ContactLaw
    from ..constraints.margin import Margin
    from ..geometry.path import Side
    from ..robot.impact import Transition
    from ..robot.kinematics import JointPath


@dataclass
class SubProblem:
    """One TOPP-RA instance between two rest points (Theorem 4.1).

    Attributes:
        gridpoints: Its gridpoints.
        sd: Path velocities at the gridpoints.
        controllable: toppra's controllable sets K (N+1, 2) of squared velocities.
        instance: The toppra algorithm instance (for feasible sets and inspection).
        x_ref: The instance works in sd^2 / x_ref (:mod:`~toppra_contact.scaling`);
            everything here is in physical units.
    """

    gridpoints: np.ndarray
    sd: np.ndarray
    controllable: np.ndarray
    instance: Any = field(repr=False)
    x_ref: float = 1.0

    @property
    def constraints(self) -> list:
        """The instance's constraints in physical units (its time scaling unwrapped)."""
        return [getattr(c, "constraint", c) for c in self.instance.constraints]

    def feasible_sets(self) -> np.ndarray:
        """Feasible squared velocities X (N+1, 2): the maximum-velocity curve is X[:, 1]."""
        return self.instance.compute_feasible_sets() * self.x_ref


class Plan(Protocol):
    """A planned motion as its helpers read it: the fields and methods of
    :class:`~toppra_contact.planning.trajectory.ContourPlan`, which documents them.

    A structural type: ``ContourPlan`` and ``ThirdOrderPlan`` are plans without naming this class.
    The helpers call the methods (not the functions behind them), so that a subclass's own law of
    motion (``ThirdOrderPlan.path_states``) reaches every sample they take.
    """

    joint_path: JointPath
    laws: list[ContactLaw]
    torque_limit: np.ndarray
    gridpoints: np.ndarray
    sd: np.ndarray
    transitions: list[Transition]
    subproblems: list[SubProblem]
    solve_seconds: float
    timings: dict[str, float]
    gravity_compensated: bool
    jerk_limit: np.ndarray | None
    torque_rate_limit: np.ndarray | None
    margin: Margin | None

    @property
    def sdd(self) -> np.ndarray: ...

    @property
    def t_grid(self) -> np.ndarray: ...

    @property
    def tf(self) -> float: ...

    @property
    def t_entry(self) -> float: ...

    @property
    def t_exit(self) -> float: ...

    @property
    def durations(self) -> dict[str, float]: ...

    def time_at(self, s: float) -> float: ...

    def path_states(self, interval: np.ndarray, fraction: np.ndarray) -> tuple[np.ndarray, ...]: ...

    def states(self, interval: np.ndarray, fraction: np.ndarray, rates: bool = True) -> dict[str, np.ndarray]: ...

    def at(self, t: float | np.ndarray, side: Side = "right") -> dict[str, np.ndarray]: ...

    def command_torques(self, states: dict[str, np.ndarray]) -> np.ndarray: ...

    def sample(self, inner: int = 3, two_sided: bool = False) -> dict[str, np.ndarray]: ...
