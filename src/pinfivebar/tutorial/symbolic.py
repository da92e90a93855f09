r"""The tutorial's Question 1 done symbolically: Lagrange's equations of the parallelogram.

:func:`lagrange_derivation` derives the dynamics of the tutorial's parallelogram from
first principles with sympy, for four identical links (mass ``m``, length ``l``, centre
of mass at ``l_m`` from the proximal joint, inertia ``I`` about the centre of mass) and
motor angles ``q = (q_L, q_R)``:

1. The links' centres of mass and absolute angles from the geometry, with
   ``e(a) = (cos a, sin a)``:

   - left proximal: ``l_m e(q_L)``, angle ``q_L``;
   - left distal, hinged at ``l e(q_L)`` and parallel to the right proximal link:
     ``l e(q_L) + l_m e(q_R)``, angle ``q_R``;
   - right proximal: ``l_m e(q_R)``, angle ``q_R``;
   - right distal, hinged at ``l e(q_R)``: ``l e(q_R) + l_m e(q_L)``, angle ``q_L``.

2. The kinetic energy, with the velocities differentiated in time:

   .. math:: T = \sum_{links} \tfrac12 m |\dot c|^2 + \tfrac12 I \omega^2

   (no potential energy: gravity is normal to the plane of motion).

3. The mass matrix as the Hessian of ``T`` in the rates, ``H = d^2 T / d\dot q^2``.

4. Lagrange's equations with ``q_L(t)``, ``q_R(t)`` as functions of time,

   .. math:: \tau = \frac{d}{dt}\frac{\partial T}{\partial \dot q}
             - \frac{\partial T}{\partial q} = H(q) \ddot q + V(q, \dot q),

   and the velocity terms ``V`` are what remains after taking away ``H \ddot q``.

The result simplifies to the tutorial's ``H = [[alpha, beta], [beta, alpha]]`` and
``V = [[0, -gamma], [gamma, 0]] (q_L_dot^2, q_R_dot^2)`` with
``alpha = 2 m l_m^2 + m l^2 + 2 I``, ``beta = 2 m l l_m cos(q_R - q_L)`` and
``gamma = 2 m l l_m sin(q_R - q_L)``. :func:`mass_matrix` and :func:`coriolis_forces`
evaluate the derived expressions numerically (``sympy.lambdify``).
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import sympy as sp

from .._validation import as_vector
from ..exceptions import InvalidInputError

if TYPE_CHECKING:
    from ..model.geometry import Link
    from .analytic import TutorialModel

__all__ = ["LagrangeDerivation", "coriolis_forces", "lagrange_derivation", "mass_matrix"]

_PARAMETER_FIELDS = ("mass", "length", "com_distance", "inertia")


class LagrangeDerivation(NamedTuple):
    """Symbols and expressions of the parallelogram's Lagrange derivation.

    Attributes:
        q_L: Left motor angle [rad].
        q_R: Right motor angle [rad].
        v_L: Its rate, q_L_dot [rad/s].
        v_R: q_R_dot [rad/s].
        a_L: Acceleration q_L_ddot [rad/s^2].
        a_R: q_R_ddot [rad/s^2].
        m: Link mass [kg].
        l: Link length [m].
        l_m: Distance of a link's centre of mass from its proximal joint [m].
        I: Link inertia about its centre of mass [kg m^2].
        com_positions: Centres of mass (x, y) [m] of the left proximal, left distal,
            right proximal and right distal links, each a 2 x 1 sympy Matrix.
        link_angles: Absolute angles of the same four links [rad].
        kinetic_energy: T(q, q_dot) [J].
        mass_matrix: H(q) = d^2 T / d q_dot^2, a 2 x 2 sympy Matrix [kg m^2].
        coriolis: V(q, q_dot) = tau - H q_ddot, a 2 x 1 sympy Matrix [N m].
        torque: Lagrange's tau = d/dt dT/dq_dot - dT/dq, a 2 x 1 sympy Matrix [N m].
        alpha: The tutorial's alpha = 2 m l_m^2 + m l^2 + 2 I [kg m^2].
        beta: beta = 2 m l l_m cos(q_R - q_L) [kg m^2].
        gamma: gamma = 2 m l l_m sin(q_R - q_L) [kg m^2].
    """

    q_L: sp.Symbol
    q_R: sp.Symbol
    v_L: sp.Symbol
    v_R: sp.Symbol
    a_L: sp.Symbol
    a_R: sp.Symbol
    m: sp.Symbol
    l: sp.Symbol  # noqa: E741 - the tutorial's notation
    l_m: sp.Symbol
    I: sp.Symbol  # noqa: E741 - the tutorial's notation
    com_positions: tuple[sp.Matrix, sp.Matrix, sp.Matrix, sp.Matrix]
    link_angles: tuple[sp.Expr, sp.Expr, sp.Expr, sp.Expr]
    kinetic_energy: sp.Expr
    mass_matrix: sp.Matrix
    coriolis: sp.Matrix
    torque: sp.Matrix
    alpha: sp.Expr
    beta: sp.Expr
    gamma: sp.Expr

    @property
    def q(self) -> sp.Matrix:
        """Motor angles (q_L, q_R) as a 2 x 1 Matrix."""
        return sp.Matrix([self.q_L, self.q_R])

    @property
    def v(self) -> sp.Matrix:
        """Motor rates (q_L_dot, q_R_dot) as a 2 x 1 Matrix."""
        return sp.Matrix([self.v_L, self.v_R])

    @property
    def tutorial_mass_matrix(self) -> sp.Matrix:
        """The tutorial's [[alpha, beta], [beta, alpha]]."""
        return sp.Matrix([[self.alpha, self.beta], [self.beta, self.alpha]])

    @property
    def tutorial_coriolis(self) -> sp.Matrix:
        """The tutorial's [[0, -gamma], [gamma, 0]] (q_L_dot^2, q_R_dot^2)."""
        return sp.Matrix([[0, -self.gamma], [self.gamma, 0]]) * sp.Matrix(
            [self.v_L**2, self.v_R**2])


def _unit(angle: sp.Expr) -> sp.Matrix:
    """e(angle) = (cos angle, sin angle)."""
    return sp.Matrix([sp.cos(angle), sp.sin(angle)])


@functools.lru_cache(maxsize=1)
def lagrange_derivation() -> LagrangeDerivation:
    """Derive the parallelogram's kinetic energy, mass matrix and Lagrange equations.

    The derivation is done once per process and cached (it takes about a second).

    Returns:
        The :class:`LagrangeDerivation`, with ``mass_matrix`` and ``coriolis`` simplified.

    Example:
        >>> d = lagrange_derivation()
        >>> d.mass_matrix[0, 1]
        2*l*l_m*m*cos(q_L - q_R)
    """
    m, l, l_m, inertia = sp.symbols("m l l_m I", positive=True)  # noqa: E741
    q_L, q_R = sp.symbols("q_L q_R", real=True)
    v_L, v_R = sp.symbols("qdot_L qdot_R", real=True)
    a_L, a_R = sp.symbols("qddot_L qddot_R", real=True)
    t = sp.Symbol("t", real=True)
    # The motor angles as functions of time, so that sympy differentiates in time.
    fl, fr = sp.Function("q_L")(t), sp.Function("q_R")(t)

    def poses(angle_l: sp.Expr, angle_r: sp.Expr) -> tuple[list[sp.Matrix], list[sp.Expr]]:
        coms = [l_m * _unit(angle_l),                       # left proximal
                l * _unit(angle_l) + l_m * _unit(angle_r),  # left distal, parallel to right
                l_m * _unit(angle_r),                       # right proximal
                l * _unit(angle_r) + l_m * _unit(angle_l)]  # right distal, parallel to left
        return coms, [angle_l, angle_r, angle_r, angle_l]

    coms_t, angles_t = poses(fl, fr)
    kinetic_t = sum((m * c.diff(t).dot(c.diff(t)) / 2 + inertia * w.diff(t) ** 2 / 2
                     for c, w in zip(coms_t, angles_t, strict=True)), sp.Integer(0))
    # Replace q(t), q_dot(t), q_ddot(t) by plain symbols (highest derivatives first).
    to_symbols = [(fl.diff(t, 2), a_L), (fr.diff(t, 2), a_R), (fl.diff(t), v_L),
                  (fr.diff(t), v_R), (fl, q_L), (fr, q_R)]
    kinetic = sp.simplify(kinetic_t.subs(to_symbols))
    rates = [v_L, v_R]
    mass = sp.simplify(sp.hessian(kinetic, rates))
    torque_t = [sp.diff(kinetic_t.diff(f.diff(t)), t) - kinetic_t.diff(f) for f in (fl, fr)]
    torque = sp.Matrix([sp.simplify(e.subs(to_symbols)) for e in torque_t])
    coriolis = sp.simplify(torque - mass * sp.Matrix([a_L, a_R]))
    coms, angles = poses(q_L, q_R)
    return LagrangeDerivation(
        q_L=q_L, q_R=q_R, v_L=v_L, v_R=v_R, a_L=a_L, a_R=a_R, m=m, l=l, l_m=l_m, I=inertia,
        com_positions=tuple(coms), link_angles=tuple(angles), kinetic_energy=kinetic,
        mass_matrix=mass, coriolis=coriolis, torque=torque,
        alpha=2 * m * l_m**2 + m * l**2 + 2 * inertia,
        beta=2 * m * l * l_m * sp.cos(q_R - q_L),
        gamma=2 * m * l * l_m * sp.sin(q_R - q_L),
    )


@functools.lru_cache(maxsize=1)
def _numeric() -> tuple[Any, Any]:
    """The derived H and V as numpy functions of (q_L, q_R[, v_L, v_R], m, l, l_m, I)."""
    d = lagrange_derivation()
    params = (d.m, d.l, d.l_m, d.I)
    h = sp.lambdify((d.q_L, d.q_R, *params), d.mass_matrix, modules="numpy")
    v = sp.lambdify((d.q_L, d.q_R, d.v_L, d.v_R, *params), d.coriolis, modules="numpy")
    return h, v


def _parameters(link: Link | TutorialModel | None) -> tuple[float, float, float, float]:
    """(m, l, l_m, I) of the four identical links; default the tutorial's."""
    if link is None:
        from .analytic import TutorialModel

        link = TutorialModel()
    missing = [name for name in _PARAMETER_FIELDS if not hasattr(link, name)]
    if missing:
        raise InvalidInputError(
            f"link must have attributes {list(_PARAMETER_FIELDS)} (a pinfivebar.Link or "
            f"pinfivebar.tutorial.TutorialModel); {type(link).__name__} lacks {missing}")
    return tuple(float(getattr(link, name)) for name in _PARAMETER_FIELDS)  # type: ignore[return-value]


def mass_matrix(q: np.ndarray, link: Link | TutorialModel | None = None) -> np.ndarray:
    """The derived mass matrix H(q) evaluated numerically, shape (2, 2) [kg m^2].

    Args:
        q: Motor angles (q_L, q_R) [rad].
        link: Parameters of the four identical links (``mass``, ``length``,
            ``com_distance``, ``inertia``): a :class:`~pinfivebar.Link` or a
            :class:`~pinfivebar.tutorial.TutorialModel`; None uses the tutorial's.

    Raises:
        InvalidInputError: If q is not 2 finite numbers or ``link`` lacks a parameter.
    """
    q = as_vector(q, 2, "q")
    return np.array(_numeric()[0](q[0], q[1], *_parameters(link)), dtype=float)


def coriolis_forces(q: np.ndarray, v: np.ndarray,
                    link: Link | TutorialModel | None = None) -> np.ndarray:
    """The derived velocity terms V(q, q_dot) evaluated numerically, shape (2,) [N m].

    Args:
        q: Motor angles (q_L, q_R) [rad].
        v: Motor speeds (q_L_dot, q_R_dot) [rad/s].
        link: Parameters of the four identical links; None uses the tutorial's.

    Raises:
        InvalidInputError: If q or v is not 2 finite numbers or ``link`` lacks a parameter.
    """
    q = as_vector(q, 2, "q")
    v = as_vector(v, 2, "v")
    out = _numeric()[1](q[0], q[1], v[0], v[1], *_parameters(link))
    return np.array(out, dtype=float).reshape(2)
