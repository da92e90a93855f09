"""Working modes (inverse kinematics) and assembly modes (forward kinematics) of a five-bar.

A five-bar's motor angles for a given endpoint are not unique: each leg's elbow can lie
on either side of the line from its motor to the endpoint. The **working mode** names
both choices as two signs, left then right: the sign of the cross product
``(P - A) x (E - A)`` where ``A`` is the motor axis, ``E`` the elbow (passive joint)
and ``P`` the endpoint. The tutorial's configuration (``q_L > q_R``) is ``"+-"``.

The endpoint for given motor angles is not unique either: the two distal links can
meet on either side of the line joining the elbows. The **assembly mode** is the sign
of ``(E_R - E_L) x (P - E_L)``: ``"+"`` or ``"-"``. The tutorial's parallelogram
(endpoint at ``l (e(q_L) + e(q_R))`` with ``q_L > q_R``) is ``"+"``.
"""

from __future__ import annotations

from ..exceptions import InvalidInputError

__all__ = ["ASSEMBLY_MODES", "WORKING_MODES", "check_assembly_mode", "check_working_mode"]

WORKING_MODES = ("+-", "-+", "++", "--")
ASSEMBLY_MODES = ("+", "-")


def check_working_mode(mode: str) -> tuple[float, float]:
    """Return the (left, right) elbow signs of a working mode.

    Raises:
        InvalidInputError: If ``mode`` is not one of :data:`WORKING_MODES`.
    """
    if mode not in WORKING_MODES:
        raise InvalidInputError(
            f"unknown working mode {mode!r}; valid modes: {list(WORKING_MODES)}")
    return (1.0 if mode[0] == "+" else -1.0, 1.0 if mode[1] == "+" else -1.0)


def check_assembly_mode(mode: str) -> float:
    """Return the sign of an assembly mode.

    Raises:
        InvalidInputError: If ``mode`` is not one of :data:`ASSEMBLY_MODES`.
    """
    if mode not in ASSEMBLY_MODES:
        raise InvalidInputError(
            f"unknown assembly mode {mode!r}; valid modes: {list(ASSEMBLY_MODES)}")
    return 1.0 if mode == "+" else -1.0
