"""The result of a simulation: its arrays, status and summary (``SimulationResult``)."""

from __future__ import annotations

import math
import os
from dataclasses import MISSING, dataclass, field, fields
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .._io import atomic_write
from ..exceptions import InvalidInputError, RobotFileError

__all__ = ["Crossing", "SimulationResult", "TrackingError", "saturation_reason"]

#: Share of the samples at which some motor's torque must be clipped by its effort limit
#: for a run to count as ``"saturated"`` (with a large error, see
#: :func:`saturation_reason`). A reach that touches its limit for a moment at the start
#: (a PD's first kick, a few samples of a feedforward peak) is below it; a run held at
#: the limit for a twentieth of its length is not.
SATURATION_FRACTION = 0.05
#: Endpoint error [m] beyond which a saturated run of a closed robot (task-space tracking)
#: counts as ``"saturated"``: 10 mm, a few percent of these robots' links (0.1-0.3 m)
#: and of their reaches, an order of magnitude above what a saturation-free run of the
#: built-in controllers misses by, and far below the 100-400 mm of a motion the motors
#: cannot make in its time.
SATURATION_ERROR_TOLERANCE = 0.01
#: Motor-angle error [rad] beyond which a saturated run of a serial robot (joint-space
#: tracking, no endpoint) counts as ``"saturated"``: 0.05 rad (2.9 deg), which at a
#: 0.2 m link moves its tip by 10 mm, the task-space tolerance.
SATURATION_JOINT_ERROR_TOLERANCE = 0.05


class TrackingError(NamedTuple):
    """Tracking error of a run: of the endpoint [m], or of the joints [rad] for a serial robot.

    Attributes:
        rms: Root mean square of |x - x_desired| over the run [m] (``space == "task"``),
            or of |q - q_desired| [rad] (``space == "joint"``: a robot without an
            endpoint, whose ``x`` is NaN).
        max: Its maximum [m] or [rad], as ``rms``.
        space: ``"task"`` (endpoint error [m]) or ``"joint"`` (motor-angle error [rad]).
    """

    rms: float
    max: float
    space: str = "task"

    @property
    def unit(self) -> str:
        """The unit of :attr:`rms` and :attr:`max`: ``"m"`` or ``"rad"``."""
        return "m" if self.space == "task" else "rad"

    @property
    def name(self) -> str:
        """What is measured, ``"endpoint"`` or ``"joint"`` (as in the summary's keys)."""
        return "endpoint" if self.space == "task" else "joint"


class Crossing(NamedTuple):
    """A crossing of a type 2 singularity: the loop passed into its other assembly mode.

    Attributes:
        time: When the distal links were aligned [s] (between two samples, linear).
        before: The assembly mode before it, ``"+"`` or ``"-"``
            (:data:`~pinfivebar.model.modes.ASSEMBLY_MODES`).
        after: The assembly mode after it.
    """

    time: float
    before: str
    after: str


@dataclass(frozen=True)
class SimulationResult:
    """Arrays of a simulated run, sampled every ``dt`` (N samples).

    Attributes:
        t: Times [s], shape (N,).
        q: Motor angles [rad], shape (N, n).
        v: Motor speeds [rad/s], shape (N, n).
        tau: Applied (held, saturated) motor torques [N m], shape (N, n); ``tau[i]`` acts
            on [t_i, t_{i+1}).
        tau_commanded: Controller torques in effect before saturation [N m] (delayed by
            ``control_delay`` periods when there is one).
        saturated: True where the effort limit clipped the torque, shape (N, n).
        x: Endpoint [m], shape (N, 2) (NaN for a serial robot).
        q_desired: Reference motor angles [rad], shape (N, n).
        v_desired: Reference motor speeds [rad/s], shape (N, n).
        x_desired: Reference endpoint [m], shape (N, 2).
        q_full: Tree configurations [rad], shape (N, nq).
        closure_residual: Distance between the closure frames [m], shape (N,).
        status: One of :data:`STATUSES`, decided in this order:

            - ``"diverged"``: stopped early (see ``reason``);
            - ``"unstable"``: ran to the end, but the torque command oscillates at the
              control rate without decaying: the loop is above its stability bound, see
              :mod:`pinfivebar.simulation.oscillation`;
            - ``"saturated"``: ran to the end with a stable loop, but the effort limit
              clipped the torque of some motor in at least :data:`SATURATION_FRACTION`
              of the samples *and* the maximum tracking error exceeds
              :data:`SATURATION_ERROR_TOLERANCE` [m] (endpoint, a closed robot) or
              :data:`SATURATION_JOINT_ERROR_TOLERANCE` [rad] (motor angles, a serial
              robot): the motors could not follow the reference (see
              :func:`saturation_reason`);
            - ``"ok"``: none of these.
        diverged_at: Time the run diverged [s] (NaN if it did not).
        reason: Why the status is not ``"ok"``, with its numbers ("" if it is).
        controller: Name of the controller.
        dt: Integration step [s].
        control_period: Controller period [s].
        robot_source: File the robot was loaded from ("" if none).
        robot_record: The robot itself as JSON: the text of its URDF (or MJCF) and
            sidecar, its gravity and modes (:class:`pinfivebar.io.record.RobotRecord`;
            "" if it has no readable file, and in results saved before it existed).
        q_measured: The motor angles the controller read [rad], shape (N, n), each control
            tick's reading held until the next (a run with a ``sensor``); shape (0, n)
            without a sensor (the controller read ``q``).
        v_measured: The speeds it estimated from them [rad/s], the same way.
        endpoint_force: The force from outside on the endpoint [N], shape (N, 2), held
            over each step (``simulate(..., endpoint_force=f)``), or the wrench on the
            ``force_frame`` [N, N m], shape (N, 6); shape (0, 2) without one.
        crossings: The run's crossings of type 2 singularities (:class:`Crossing`), in
            time order: the plant is integrated in tree coordinates, where the dynamics
            stay regular there, so a crossing is recorded, not a failure. Motor
            coordinates do not determine the state at a crossing: the motor-space terms
            (H, the bias) are singular there. Empty for a general loop (no assembly
            modes in closed form) and a serial robot.
        v_full: Tree speeds [rad/s], shape (N, nv): every joint's, the free joints of a
            loop with free spins (:attr:`pinfivebar.Robot.free_joints`) included; shape
            (0, 0) in results saved before it existed.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    tau_commanded: np.ndarray
    saturated: np.ndarray
    x: np.ndarray
    q_desired: np.ndarray
    v_desired: np.ndarray
    x_desired: np.ndarray
    q_full: np.ndarray
    closure_residual: np.ndarray
    status: str
    diverged_at: float
    reason: str
    controller: str
    dt: float
    control_period: float
    robot_source: str
    robot_record: str = ""
    q_measured: np.ndarray = field(default_factory=lambda: np.empty((0, 0)))
    v_measured: np.ndarray = field(default_factory=lambda: np.empty((0, 0)))
    endpoint_force: np.ndarray = field(default_factory=lambda: np.empty((0, 2)))
    v_full: np.ndarray = field(default_factory=lambda: np.empty((0, 0)))
    crossings: tuple[Crossing, ...] = ()

    @property
    def ok(self) -> bool:
        """True if ``status`` is ``"ok"``: the run reached its end, stable, on its reference.

        False for ``"saturated"`` (it ran to the end, but its motors were at their limit
        and it missed the reference), for ``"unstable"`` (its torque oscillates at the
        control rate) as for ``"diverged"`` (it stopped early).
        """
        return self.status == "ok"

    def tracking_error(self) -> TrackingError:
        """RMS and maximum tracking error [m], or [rad] for a serial robot.

        Returns:
            The endpoint error [m]; for a serial robot (no endpoint), the motor-angle error
            [rad]. Its ``space`` says which.
        """
        if np.all(np.isnan(self.x_desired)):
            err = np.linalg.norm(self.q - self.q_desired, axis=1)
            space = "joint"
        else:
            err = np.linalg.norm(self.x - self.x_desired, axis=1)
            space = "task"
        return TrackingError(float(np.sqrt(np.mean(err**2))), float(np.max(err)), space)

    def summary(self) -> dict:
        """Plain-number summary: status, errors, closure residual [m], saturation.

        The error keys name what they measure and its unit: ``rms_endpoint_error_m`` and
        ``max_endpoint_error_m`` for a robot with an endpoint, ``rms_joint_error_rad`` and
        ``max_joint_error_rad`` for a serial robot.
        """
        err = self.tracking_error()
        return {
            "controller": self.controller,
            "status": self.status,
            "diverged_at_s": None if math.isnan(self.diverged_at) else self.diverged_at,
            "reason": self.reason,
            f"rms_{err.name}_error_{err.unit}": err.rms,
            f"max_{err.name}_error_{err.unit}": err.max,
            "max_closure_residual_m": float(np.max(self.closure_residual)),
            "saturated_fraction": float(np.mean(np.any(self.saturated, axis=1))),
            "duration_s": float(self.t[-1] - self.t[0]),
            "dt_s": self.dt,
            "control_period_s": self.control_period,
        }

    def save(self, path: str | os.PathLike) -> Path:
        """Save to a compressed ``.npz`` file, written atomically.

        Args:
            path: Destination, used as given (no ``.npz`` is appended).

        Raises:
            OutputPathError: If ``path`` is a directory, a device, a FIFO or a socket, lies
                under a regular file, or is not a path.
        """
        arrays = {f.name: getattr(self, f.name) for f in fields(self)}
        # The crossings as (K, 3) numbers: time [s], mode before and after as +1 / -1.
        arrays["crossings"] = np.array(
            [(c.time, _SIGNS[c.before], _SIGNS[c.after]) for c in self.crossings],
            dtype=float).reshape(-1, 3)

        def _write(tmp: str) -> None:
            with open(tmp, "wb") as fh:
                np.savez_compressed(fh, **arrays)

        return atomic_write(path, _write)

    @classmethod
    def load(cls, path: str | os.PathLike) -> SimulationResult:
        """Load a result saved by :meth:`save` (also one saved before ``robot_record``).

        Every array is checked: its type, its shape and that the shapes agree (N samples,
        n motors, nq tree coordinates) with each other and with the stored robot (which
        must load); the times must be finite and non-decreasing, and the arrays finite
        where a simulation writes only finite numbers (a diverged run's are cut at its
        first non-finite value); ``diverged_at`` is a time of a diverged run, else NaN.

        Raises:
            InvalidInputError: If ``path`` is not a file path.
            RobotFileError: If the file is missing, a directory, not a ``.npz`` archive (a
                ``.npy`` array, an empty, truncated or corrupted file), or not a saved
                result (a field missing, of the wrong type or shape).
        """
        if not isinstance(path, str | os.PathLike):
            raise InvalidInputError(
                f"path must be a file path (str or os.PathLike), got {path!r}")
        path = Path(path)
        if os.path.isdir(path):
            raise RobotFileError(f"{path} is a directory, not a saved result (.npz file)")
        if not os.path.isfile(path):
            raise RobotFileError(f"result file not found: {path}")
        raw = _read_npz(path, [f.name for f in fields(cls)])
        missing = [f.name for f in fields(cls) if f.name not in raw and f.default is MISSING
                   and f.name not in _SINCE]
        if missing:
            raise RobotFileError(
                f"{path} is not a saved pinfivebar SimulationResult: it lacks {missing}")
        return cls(**_checked_fields(raw, path))


def saturation_reason(result: SimulationResult) -> str:
    """Why a run that ended, with a stable loop, is ``"saturated"``; "" if it is not.

    The rule: the effort limit clipped the torque of some motor in at least
    :data:`SATURATION_FRACTION` of the samples, and the maximum tracking error
    (:meth:`SimulationResult.tracking_error`) exceeds :data:`SATURATION_ERROR_TOLERANCE`
    [m] (the endpoint of a closed robot) or :data:`SATURATION_JOINT_ERROR_TOLERANCE`
    [rad] (the motor angles of a serial robot). Either alone is not enough: a run may
    ride its limits and still track (a bang-bang-like reach), or miss a reference
    without saturating (low gains), which is the controller's business, not the
    motors'. The status is decided from the result's arrays, so it is the same on
    every backend.

    Args:
        result: A run (its ``status`` is not read).

    Returns:
        The reason, with the saturated share of the samples and the RMS and maximum
        error in [mm] (task space) or [rad] (joint space); "" if the rule does not apply.
    """
    if len(result.t) == 0 or not np.any(result.saturated):
        return ""
    fraction = float(np.mean(np.any(result.saturated, axis=1)))
    if fraction < SATURATION_FRACTION:
        return ""
    err = result.tracking_error()
    if err.space == "task":
        tolerance = SATURATION_ERROR_TOLERANCE
        if not err.max > tolerance:
            return ""
        errors = (f"endpoint error RMS {err.rms * 1e3:.1f} mm, max {err.max * 1e3:.1f} mm > "
                  f"{tolerance * 1e3:g} mm")
    else:
        tolerance = SATURATION_JOINT_ERROR_TOLERANCE
        if not err.max > tolerance:
            return ""
        errors = f"joint error RMS {err.rms:.4g} rad, max {err.max:.4g} rad > {tolerance:g} rad"
    return (f"the torque was saturated at {fraction:.1%} of the samples (>= "
            f"{SATURATION_FRACTION:.0%}) and the run missed its reference: {errors} (the motors, "
            f"at their limits, could not follow it; planning.check_feasible tells whether a "
            f"reference fits the limits)")


#: An assembly mode as the sign stored in a result file.
_SIGNS = {"+": 1.0, "-": -1.0}


def _read_npz(path: Path, names: list[str]) -> dict[str, np.ndarray]:
    """The arrays called ``names`` in the ``.npz`` archive at ``path`` (those present)."""
    size = path.stat().st_size
    if size == 0:
        raise RobotFileError(f"{path} is empty (0 bytes), not a saved result (.npz file)")
    try:
        archive = np.load(path, allow_pickle=False)
        if not isinstance(archive, np.lib.npyio.NpzFile):
            raise RobotFileError(
                f"{path} holds a single array (a .npy file), not a saved result (a .npz "
                "archive of its fields)")
        with archive as npz:
            return {name: npz[name] for name in names if name in npz.files}
    except RobotFileError:
        raise
    # A damaged archive fails in zipfile, zlib or numpy's header parser, with many types
    # (BadZipFile, zlib.error, EOFError, ValueError, NotImplementedError, ...).
    except Exception as exc:
        raise RobotFileError(
            f"{path} ({size} bytes) is not a readable .npz archive (truncated, corrupted or "
            f"of another format): {type(exc).__name__}: {exc}") from exc


#: Fields of a result by kind: per-sample arrays with their trailing shape ("n" motors,
#: "nq" tree coordinates), and scalars.
_VECTORS = {"t": (), "closure_residual": ()}
_MATRICES: dict[str, str | int] = {
    "q": "n", "v": "n", "tau": "n", "tau_commanded": "n", "saturated": "n", "q_desired": "n",
    "v_desired": "n", "x": 2, "x_desired": 2, "q_full": "nq"}
#: Fields added after results were first saved: a file without one loads with its default.
_SINCE = ("v_full",)
_TEXTS = ("status", "reason", "controller", "robot_source", "robot_record")
#: The outcomes a result can have (see :attr:`SimulationResult.status`).
STATUSES = ("ok", "saturated", "unstable", "diverged")
_NUMBERS = ("diverged_at", "dt", "control_period")


def _describe(value: np.ndarray) -> str:
    if value.ndim == 0:
        return f"{value.item()!r} ({value.dtype})"
    return f"a {value.dtype} array of shape {value.shape}"


def _checked_fields(raw: dict[str, np.ndarray], path: Path) -> dict:
    """The fields of a result read from ``path``, checked and converted."""

    def fail(name: str, expected: str) -> RobotFileError:
        return RobotFileError(f"{path} is not a valid saved SimulationResult: {name} must be "
                              f"{expected}, got {_describe(raw[name])}")

    values: dict = {}
    for name in _TEXTS:
        if name in raw:
            if raw[name].shape != () or raw[name].dtype.kind != "U":
                raise fail(name, "a string")
            values[name] = str(raw[name][()])
    if values.get("status") not in STATUSES:
        raise fail("status", f"one of {list(STATUSES)}")
    for name in _NUMBERS:
        if raw[name].shape != () or raw[name].dtype.kind not in "iuf":
            raise fail(name, "a real number")
        values[name] = float(raw[name])
    for name in ("dt", "control_period"):
        if not (math.isfinite(values[name]) and values[name] > 0.0):
            raise fail(name, "a finite number > 0 [s]")
    t = raw["t"]
    if t.ndim != 1 or len(t) < 1 or t.dtype.kind not in "iuf":
        raise fail("t", "a non-empty vector of times [s], shape (N,)")
    n_samples = len(t)
    q, q_full = raw["q"], raw["q_full"]
    if q.ndim != 2 or q.shape[0] != n_samples or q.shape[1] < 1:
        raise fail("q", f"an array of shape (N, n) with N = {n_samples} (the samples of t) "
                        "and n >= 1 motors")
    n = q.shape[1]
    if q_full.ndim != 2 or q_full.shape[0] != n_samples or q_full.shape[1] < n:
        raise fail("q_full", f"an array of shape (N, nq) with N = {n_samples} (the samples "
                             f"of t) and nq >= n = {n} (the motors of q)")
    sizes = {"n": n, "nq": q_full.shape[1]}
    names: list[str] = [*_VECTORS, *_MATRICES]
    for name in names:
        value = raw[name]
        width = _MATRICES.get(name)
        shape = ((n_samples,) if width is None
                 else (n_samples, width if isinstance(width, int) else sizes[width]))
        kinds = "b" if name == "saturated" else "iuf"
        if value.shape != shape or value.dtype.kind not in kinds:
            what = "booleans" if kinds == "b" else "real numbers"
            dims = "(N,)" if width is None else f"(N, {width})"
            raise fail(name, f"an array of {what} of shape {dims} = {shape} (N samples of "
                             f"t, n motors of q, nq coordinates of q_full)")
        values[name] = value if kinds == "b" else value.astype(float, copy=False)
    if not (np.all(np.isfinite(values["t"])) and np.all(np.diff(values["t"]) >= 0.0)):
        raise RobotFileError(
            f"{path} is not a valid saved SimulationResult: t must be finite, non-decreasing "
            f"times [s]")
    for name in ("q_measured", "v_measured"):
        if name in raw:
            value = raw[name]
            if (value.ndim != 2 or value.shape[0] not in (0, n_samples) or value.shape[1] != n
                    or value.dtype.kind not in "iuf"):
                raise fail(name, f"an array of real numbers of shape (N, n) = ({n_samples}, "
                                 f"{n}) (a run with a sensor) or (0, {n})")
            values[name] = value.astype(float, copy=False)
    if "endpoint_force" in raw:
        value = raw["endpoint_force"]
        if (value.ndim != 2 or value.shape[0] not in (0, n_samples)
                or value.shape[1] not in (2, 6) or value.dtype.kind not in "iuf"):
            raise fail("endpoint_force", f"an array of real numbers of shape (N, 2) or (N, 6) "
                                         f"with N = {n_samples} (a run with an endpoint force "
                                         f"or a frame wrench) or (0, 2)")
        values["endpoint_force"] = value.astype(float, copy=False)
    if "crossings" in raw:
        value = raw["crossings"]
        if (value.ndim != 2 or value.shape[1] != 3 or value.dtype.kind not in "iuf"
                or not np.all(np.isfinite(value)) or not np.all(np.isin(value[:, 1:], (-1, 1)))):
            raise fail("crossings", "an array of shape (K, 3): time [s], assembly mode before "
                                    "and after as +1 or -1")
        values["crossings"] = tuple(
            Crossing(float(t), "+" if b > 0 else "-", "+" if a > 0 else "-")
            for t, b, a in value.tolist())
    if "v_full" in raw:
        value = raw["v_full"]
        nv = q_full.shape[1]  # nq == nv: one-degree-of-freedom joints
        if (value.ndim != 2 or value.shape not in ((n_samples, nv), (0, 0))
                or value.dtype.kind not in "iuf"):
            raise fail("v_full", f"an array of real numbers of shape (N, nv) = ({n_samples}, "
                                 f"{nv}) (the samples of t, the tree speeds) or (0, 0)")
        values["v_full"] = value.astype(float, copy=False)
    _check_finite(values, path)
    if values.get("robot_record"):
        _check_robot(values, path)
    return values


#: Arrays a simulated run fills with finite numbers only: a run stops at its first
#: non-finite state or command (status "diverged", its arrays cut there). ``x`` and
#: ``x_desired`` are finite too, or NaN throughout (a serial robot has no endpoint).
_FINITE = ("q", "v", "tau", "tau_commanded", "q_desired", "v_desired", "q_full",
           "closure_residual", "q_measured", "v_measured", "v_full")


def _check_finite(values: dict, path: Path) -> None:
    """Refuse NaN or inf where a simulation never writes them, naming the first sample."""
    t = values["t"]

    def refuse(name: str, expected: str, row: int, value) -> RobotFileError:
        return RobotFileError(
            f"{path} is not a valid saved SimulationResult: {name} must be {expected} (a "
            f"simulated run stops at its first non-finite value), got {value} at sample "
            f"{row} of {len(t)} (t = {t[row]:.6g} s)")

    for name in (*_FINITE, "x", "x_desired"):
        value = values.get(name)
        if value is None or value.size == 0:
            continue
        finite = np.isfinite(value)
        if finite.all():
            continue
        if name in ("x", "x_desired") and np.isnan(value).all():
            continue  # a serial robot: no endpoint
        bad = ~finite.reshape(len(value), -1).all(axis=1)
        row = int(np.argmax(bad))
        expected = ("finite numbers" if name in _FINITE
                    else "finite numbers, or NaN throughout (a robot without an endpoint)")
        raise refuse(name, expected, row, value[row].tolist())
    status, at = values["status"], values["diverged_at"]
    if status == "diverged" and not (math.isfinite(at) and t[0] <= at <= t[-1]):
        raise RobotFileError(
            f"{path} is not a valid saved SimulationResult: diverged_at must be a time of t "
            f"([{t[0]:.6g}, {t[-1]:.6g}] s) for a diverged run, got {at}")
    if status != "diverged" and not math.isnan(at):
        raise RobotFileError(
            f"{path} is not a valid saved SimulationResult: diverged_at must be NaN for a run "
            f"whose status is {status!r} (only a diverged run stops early), got {at}")


def _check_robot(values: dict, path: Path) -> None:
    """Refuse a stored robot that does not load, or whose sizes the arrays do not have."""
    import tempfile
    import warnings

    from ..io.record import RobotRecord

    try:
        record = RobotRecord.from_json(values["robot_record"])
        with tempfile.TemporaryDirectory() as folder, warnings.catch_warnings():
            warnings.simplefilter("ignore")  # e.g. a tree's missing sidecar: as recorded
            robot = record.build(folder, backend="python")  # any backend has the sizes
    except RobotFileError as exc:
        raise RobotFileError(f"{path} is not a valid saved SimulationResult: {exc}") from exc
    n, nq = values["q"].shape[1], values["q_full"].shape[1]
    if (n, nq) != (robot.n_motors, robot.model.nq):
        raise RobotFileError(
            f"{path} is not a valid saved SimulationResult: its arrays have n = {n} motors "
            f"(q) and nq = {nq} tree coordinates (q_full), but its stored robot "
            f"{record.file_name!r} has n = {robot.n_motors} and nq = {robot.model.nq}")
