"""Exception family of pinfivebar.

Every error the package raises on purpose derives from :class:`PinFiveBarError`, so
callers can catch one type. Subclasses keep their data as attributes and put the
numbers, and where it helps the valid choices, in their message.
"""

from __future__ import annotations

__all__ = [
    "BackendError",
    "ClosureError",
    "GeometryError",
    "IdentificationError",
    "InfeasibleError",
    "InvalidInputError",
    "MemoryLimitError",
    "OutputPathError",
    "PinFiveBarError",
    "PlanningError",
    "RobotFileError",
    "SingularityError",
    "WorkspaceError",
]


class PinFiveBarError(Exception):
    """Base class of every error raised by pinfivebar."""


class InvalidInputError(PinFiveBarError, ValueError):
    """An argument has the wrong shape, type, sign or is not finite."""


class IdentificationError(InvalidInputError):
    """The data of an identification do not excite every parameter asked for.

    Their regressor (the stacked equations' matrix, columns scaled to unit norm) is
    rank-deficient: some unknowns, or combinations of them, leave the torques unchanged
    (a motor held still, a constant speed, too few distinct configurations).

    Attributes:
        rank: Numerical rank of the data's regressor [-].
        unknowns: Number of unknowns [-].
        unexcited: Names of the unknowns the data do not determine.
    """

    def __init__(self, message: str, rank: int = 0, unknowns: int = 0,
                 unexcited: tuple[str, ...] = ()):
        super().__init__(message)
        self.rank = rank
        self.unknowns = unknowns
        self.unexcited = unexcited


class OutputPathError(InvalidInputError):
    """An output cannot be written where asked.

    The destination is a directory, a device, a FIFO or a socket (or a symbolic link to
    one), lies under a regular file, or the file system refuses to create it there.

    Attributes:
        path: The destination that was asked for.
    """

    def __init__(self, message: str, path=None):
        super().__init__(message)
        self.path = path


class MemoryLimitError(InvalidInputError, MemoryError):
    """A request would need more memory than this machine has available.

    Raised before allocating, so nothing is swapped out or killed. It is also a
    :class:`MemoryError`.

    Attributes:
        needed: Estimated memory of the request [bytes].
        limit: Memory available to this process when it was asked [bytes].
    """

    def __init__(self, message: str, needed: float | None = None, limit: float | None = None):
        super().__init__(message)
        self.needed = needed
        self.limit = limit


class GeometryError(PinFiveBarError, ValueError):
    """A link or five-bar geometry is not physically valid or cannot assemble."""


class BackendError(PinFiveBarError):
    """The backend asked for cannot run this robot (see :func:`pinfivebar.available_backends`)."""


class RobotFileError(PinFiveBarError):
    """A robot description (URDF, MJCF or sidecar) is missing, malformed or inconsistent."""


class ClosureError(PinFiveBarError):
    """The kinematic loop cannot be closed at the requested motor angles.

    Attributes:
        q: Motor angles in [rad] at which closing failed.
        residual: Distance between the two closure frames in [m] at the last iterate.
    """

    def __init__(self, message: str, q=None, residual: float | None = None):
        super().__init__(message)
        self.q = q
        self.residual = residual


class SingularityError(PinFiveBarError):
    """A matrix that must be inverted is singular at the given configuration.

    Attributes:
        q: Motor angles in [rad].
        kind: ``"type 1"`` (serial: the endpoint Jacobian) or ``"type 2"`` (parallel:
            the passive part of the closure Jacobian).
        measure: The determinant that fell below its tolerance.
        time: Time along a reference in [s], when the singularity is met on a path.
        point: Endpoint position (x, y) in [m], when the singularity is met on a path.
    """

    def __init__(self, message: str, q=None, kind: str = "", measure: float | None = None,
                 time: float | None = None, point=None):
        super().__init__(message)
        self.q = q
        self.kind = kind
        self.measure = measure
        self.time = time
        self.point = point


class InfeasibleError(PinFiveBarError):
    """No motion fits the limits asked (torque, speed, acceleration) along a path.

    Raised by the planners of :mod:`pinfivebar.planning`, with where and why in the
    message (e.g. gravity alone needs more torque than a motor gives).
    """


class PlanningError(PinFiveBarError):
    """A planner's optimiser did not find a motion that meets its constraints.

    Raised by :func:`pinfivebar.planning.singularity_crossing`, with the solver's message
    and the largest constraint violation in the message.

    Attributes:
        message: The solver's own message.
        violation: Largest constraint violation at the solver's last iterate [-].
    """

    def __init__(self, text: str, message: str = "", violation: float | None = None):
        super().__init__(text)
        self.message = message
        self.violation = violation


class WorkspaceError(PinFiveBarError):
    """An endpoint target lies outside the reachable workspace.

    Attributes:
        point: The offending endpoint position (x, y) in [m].
        time: Time along a reference in [s], when the point is met on a path.
    """

    def __init__(self, message: str, point=None, time: float | None = None):
        super().__init__(message)
        self.point = point
        self.time = time
