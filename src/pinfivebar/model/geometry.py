"""Link and five-bar geometry parameters, and the named robot families.

A five-bar has two legs. Each leg is a *proximal* link driven by a motor on the base and
a *distal* link hinged at the proximal link's tip; the two distal tips meet at the
endpoint. The left motor axis is at ``(-base_separation / 2, 0)`` and the right one at
``(+base_separation / 2, 0)``; motion happens in the x-y plane.
"""

from __future__ import annotations

import math
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

from ..exceptions import GeometryError
from .motors import MotorModel

__all__ = ["FiveBarGeometry", "Link"]

_STANDARD_GRAVITY = 9.81


def _finite(value: object, name: str) -> float:
    try:
        out = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise GeometryError(f"{name} must be a number, got {value!r}") from exc
    if not math.isfinite(out):
        raise GeometryError(f"{name} must be finite, got {out}")
    return out


def _positive(value: object, name: str) -> float:
    out = _finite(value, name)
    if out <= 0.0:
        raise GeometryError(f"{name} must be > 0, got {out}")
    return out


@dataclass(frozen=True)
class Link:
    """A rigid link of a planar linkage.

    Attributes:
        length: Distance between the link's proximal joint and its tip in [m].
        mass: Mass in [kg].
        com_distance: Position of the centre of mass along the link, measured from the
            proximal joint, in [m] (may be negative for a counterweighted link).
        inertia: Moment of inertia about the normal to the plane (Izz) at the centre of
            mass in [kg m^2].
    """

    length: float
    mass: float
    com_distance: float
    inertia: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "length", _positive(self.length, "Link length [m]"))
        object.__setattr__(self, "mass", _positive(self.mass, "Link mass [kg]"))
        object.__setattr__(self, "com_distance",
                           _finite(self.com_distance, "Link com_distance [m]"))
        object.__setattr__(self, "inertia", _positive(self.inertia, "Link inertia [kg m^2]"))

    @classmethod
    def uniform_bar(cls, length: float, mass: float) -> Link:
        """A slender uniform bar: centre of mass at mid-length, Izz = m L^2 / 12.

        Args:
            length: Length in [m].
            mass: Mass in [kg].

        Raises:
            GeometryError: If a value is not a finite number > 0, or ``m L^2 / 12`` is not
                a finite float.
        """
        length = _positive(length, "Link length [m]")
        mass = _positive(mass, "Link mass [kg]")
        inertia = mass * length * length / 12.0  # inf, not OverflowError, past 1.8e308
        if not math.isfinite(inertia):
            raise GeometryError(
                f"Link.uniform_bar(length={length:g} m, mass={mass:g} kg): its inertia "
                f"m L^2 / 12 = {inertia} kg m^2 is not a finite float; valid: m L^2 / 12 < "
                f"{sys.float_info.max:.3g} kg m^2")
        return cls(length, mass, length / 2.0, inertia)


@dataclass(frozen=True)
class FiveBarGeometry:
    """Geometry and inertia of a planar five-bar linkage.

    Attributes:
        base_separation: Distance between the two motor axes in [m] (0 for a
            parallelogram / manipulandum whose motors share one axis).
        proximal_left: Link driven by the left motor.
        distal_left: Link hinged at the left proximal link's tip.
        proximal_right: Link driven by the right motor.
        distal_right: Link hinged at the right proximal link's tip.
        gravity: Gravity vector in the URDF frame in [m/s^2]; the plane of motion is x-y,
            so the default (0, 0, -9.81) is normal to it (a robot lying flat).
        motor_effort_limit: Torque limit of each motor in [N m], written to the URDF.
        motor_velocity_limit: Speed limit of each joint in [rad/s], written to the URDF.
        name: Robot name written to the URDF.
        motors: The left and right motors (:class:`~pinfivebar.MotorModel`), written to
            the sidecar's ``motors:`` entry, to the URDF (each motor joint's ``<dynamics
            damping friction>`` and finite torque limit, for other URDF readers) and to the
            MJCF; None: ideal motors.
    """

    base_separation: float
    proximal_left: Link
    distal_left: Link
    proximal_right: Link
    distal_right: Link
    gravity: tuple[float, float, float] = (0.0, 0.0, -_STANDARD_GRAVITY)
    motor_effort_limit: float = 5.0
    motor_velocity_limit: float = 20.0
    name: str = field(default="fivebar")
    motors: tuple[MotorModel, MotorModel] | None = None

    def __post_init__(self) -> None:
        sep = _finite(self.base_separation, "base_separation [m]")
        if sep < 0.0:
            raise GeometryError(f"base_separation [m] must be >= 0, got {sep}")
        object.__setattr__(self, "base_separation", sep)
        for attr in ("proximal_left", "distal_left", "proximal_right", "distal_right"):
            if not isinstance(getattr(self, attr), Link):
                raise GeometryError(
                    f"{attr} must be a pinfivebar.Link, got {getattr(self, attr)!r}")
        try:
            gravity = tuple(_finite(g, "gravity [m/s^2]") for g in self.gravity)
        except TypeError as exc:
            raise GeometryError(f"gravity must be 3 numbers [m/s^2], got {self.gravity!r}") from exc
        if len(gravity) != 3:
            raise GeometryError(f"gravity must be 3 numbers [m/s^2], got {self.gravity!r}")
        object.__setattr__(self, "gravity", gravity)
        object.__setattr__(self, "motor_effort_limit",
                           _positive(self.motor_effort_limit, "motor_effort_limit [N m]"))
        object.__setattr__(self, "motor_velocity_limit",
                           _positive(self.motor_velocity_limit, "motor_velocity_limit [rad/s]"))
        if not isinstance(self.name, str) or not self.name.replace("_", "").isalnum():
            raise GeometryError(f"name must be an alphanumeric identifier, got {self.name!r}")
        if self.motors is not None:
            motors = self.motors
            if isinstance(motors, MotorModel):
                motors = (motors, motors)
            if (not isinstance(motors, (tuple, list)) or len(motors) != 2
                    or not all(isinstance(m, MotorModel) for m in motors)):
                raise GeometryError(f"motors must be a pinfivebar.MotorModel or a pair of them "
                                    f"(left, right), got {self.motors!r}")
            object.__setattr__(self, "motors", tuple(motors))
        self._check_assembly()

    # ------------------------------------------------------------------ checks
    def _check_assembly(self) -> None:
        """Raise if the two legs' tips can never meet (the loop closes nowhere)."""
        d = self.base_separation
        l1l, l2l = self.proximal_left.length, self.distal_left.length
        l1r, l2r = self.proximal_right.length, self.distal_right.length
        outer_l, inner_l = l1l + l2l, abs(l1l - l2l)
        outer_r, inner_r = l1r + l2r, abs(l1r - l2r)
        if d >= outer_l + outer_r:
            raise GeometryError(
                f"the five-bar cannot assemble: base_separation {d} m >= total leg reach "
                f"{outer_l} + {outer_r} = {outer_l + outer_r} m (links too short to meet)"
            )
        if d + outer_r <= inner_l or d + outer_l <= inner_r:
            raise GeometryError(
                "the five-bar cannot assemble: one leg's reachable annulus "
                f"(left [{inner_l}, {outer_l}] m, right [{inner_r}, {outer_r}] m around motors "
                f"{d} m apart) lies inside the other's hole"
            )

    # ------------------------------------------------------------------ derived
    @property
    def motor_positions(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """Left and right motor axis positions (x, y) in [m]."""
        h = self.base_separation / 2.0
        return (-h, 0.0), (h, 0.0)

    @property
    def gravity_in_plane(self) -> bool:
        """True when gravity has a component in the plane of motion (a vertical mount)."""
        return math.hypot(self.gravity[0], self.gravity[1]) > 0.0

    # ------------------------------------------------------------------ families
    @classmethod
    def tutorial(cls) -> FiveBarGeometry:
        """The tutorial's parallelogram manipulandum.

        Motors on one axis (base_separation 0); all four links 0.2 m, 1 kg, centre of mass
        0.1 m from the proximal joint, Izz 0.01 kg m^2; gravity normal to the plane.
        """
        link = Link(length=0.2, mass=1.0, com_distance=0.1, inertia=0.01)
        return cls(0.0, link, link, link, link, name="fivebar")

    @classmethod
    def dextar(cls, gravity: tuple[float, float, float] = (0.0, 0.0, -_STANDARD_GRAVITY)
               ) -> FiveBarGeometry:
        """A DexTAR-style pick-and-place five-bar: motors 0.118 m apart, 0.2 m links.

        Proximal links are 0.4 kg aluminium bars, distal links 0.25 kg; equal proximal and
        distal lengths. Lies flat by default (gravity normal to the plane).
        """
        proximal = Link.uniform_bar(0.2, 0.4)
        distal = Link.uniform_bar(0.2, 0.25)
        return cls(0.118, proximal, distal, proximal, distal, gravity=gravity,
                   motor_effort_limit=10.0, name="dextar")

    @classmethod
    def pantograph(cls, gravity: tuple[float, float, float] = (0.0, 0.0, -_STANDARD_GRAVITY)
                   ) -> FiveBarGeometry:
        """A pantograph haptic device: short links (proximal 0.07 m, distal 0.09 m).

        Motors 0.04 m apart, light links (30 g proximal, 20 g distal), torque limit
        0.2 N m per motor.
        """
        proximal = Link.uniform_bar(0.07, 0.03)
        distal = Link.uniform_bar(0.09, 0.02)
        return cls(0.04, proximal, distal, proximal, distal, gravity=gravity,
                   motor_effort_limit=0.2, name="pantograph")

    @classmethod
    def bordalba(cls, viscous_friction: float = 0.0) -> FiveBarGeometry:
        """The five-bar of Bordalba, Porta and Ros (IROS 2018), with its measured parameters.

        Motors 0.12 m apart; proximal links 0.20 m, 1.2093 kg, centre of mass at 0.11 m,
        Izz 7e-3 kg m^2; distal links 0.15 m, 0.8925 kg, centre of mass at 0.0746 m, Izz
        2.3e-3 kg m^2; motors +-1.4 N m and 40 rad/s; lying flat. Its distal links are
        shorter than its proximal ones, so it meets type 2 singularities inside its
        workspace, which it crosses to change assembly mode. The optional 0.5 kg end load of
        the paper is :meth:`Robot.with_payload(0.5) <pinfivebar.Robot.with_payload>`.

        Args:
            viscous_friction: Each motor's viscous friction [N m s/rad] (the paper
                measured 0.0176); 0: ideal motors.
        """
        proximal = Link(0.20, 1.2093, 0.11, 7e-3)
        distal = Link(0.15, 0.8925, 0.0746, 2.3e-3)
        friction = _finite(viscous_friction, "viscous_friction [N m s/rad]")
        if friction < 0.0:
            raise GeometryError(f"viscous_friction [N m s/rad] must be >= 0, got {friction}")
        motors = None
        if friction > 0.0:
            motor = MotorModel(viscous_friction=friction)
            motors = (motor, motor)
        return cls(0.12, proximal, distal, proximal, distal, motor_effort_limit=1.4,
                   motor_velocity_limit=40.0, name="bordalba", motors=motors)

    @classmethod
    def vertical(cls) -> FiveBarGeometry:
        """The DexTAR-style five-bar mounted vertically: gravity -9.81 m/s^2 along -y."""
        geometry = cls.dextar(gravity=(0.0, -_STANDARD_GRAVITY, 0.0))
        return cls(geometry.base_separation, geometry.proximal_left, geometry.distal_left,
                   geometry.proximal_right, geometry.distal_right, gravity=geometry.gravity,
                   motor_effort_limit=geometry.motor_effort_limit, name="vertical_fivebar")

    # ------------------------------------------------------------------ files
    def urdf_string(self) -> str:
        """The URDF of the robot's tree (two open chains) as text."""
        from .description import urdf_xml

        return urdf_xml(self)

    def sidecar_string(self) -> str:
        """The loop-closure and motor sidecar (Extended-URDF YAML) as text."""
        from .description import sidecar_yaml

        return sidecar_yaml(self)

    def write_urdf(self, path: str | os.PathLike) -> Path:
        """Write the URDF to ``path`` and its sidecar beside it (same stem, ``.yaml``).

        Both files are written as a set: both are replaced, or neither (a sidecar that
        cannot be written leaves an existing URDF as it was).

        Args:
            path: Destination of the URDF file.

        Returns:
            The URDF path.

        Raises:
            OutputPathError: If either file cannot be written (nothing is replaced).
        """
        from .._io import atomic_write_texts

        urdf_path = Path(path)
        atomic_write_texts([(urdf_path, self.urdf_string()),
                            (urdf_path.with_suffix(".yaml"), self.sidecar_string())])
        return urdf_path
