"""The inputs of a command-line run: gains, loop options, output folder, ``--from``.

Everything a run takes is resolved here into plain values and recorded in its
``summary.json`` (``"inputs"``), so that the run can be repeated from that file
(``pinfivebar simulate --from summary.json``, ``pinfivebar sweep --from summary.json``):
the recorded ``"arguments"`` are the resolved values of the command line's options (None
for an option whose default follows from others, such as ``end_time``, the reach's
duration), read back as the defaults of a new run.
"""

from __future__ import annotations

import json
import math
import os
import stat
from collections.abc import Iterable
from pathlib import Path

from .._io import check_destination
from ..control.controllers import ComputedTorqueController
from ..exceptions import InvalidInputError, OutputPathError
from ..io.provenance import LOOP_DEFAULTS
from ..tutorial.reach import TUTORIAL_K, TUTORIAL_k

__all__ = ["CT_NATURAL_FREQUENCY", "CT_SWEEP_FREQUENCIES", "SIMULATE_FORMAT", "SWEEP_FORMAT",
           "prepare_output_folder", "read_recorded_inputs", "read_simulate_inputs",
           "resolve_gains", "simulate_kwargs", "split_loop"]

#: Natural frequency omega_n [rad/s] of the computed-torque controller's default error
#: dynamics, critically damped: kp = omega_n^2 [1/s^2], kd = 2 omega_n [1/s]. An error
#: settles in about 4 / omega_n = 0.2 s, ten times faster than the 2 s reach.
CT_NATURAL_FREQUENCY = 20.0
#: The natural frequencies omega_n [rad/s] ``sweep --controllers computed-torque`` runs by
#: default: 10 to 150 rad/s by 10, across the 100 Hz loop's threshold omega_n = 1 / T.
CT_SWEEP_FREQUENCIES = tuple(10.0 * i for i in range(1, 16))
#: The loop options that describe what the controller reads (see :func:`split_loop`).
SENSOR_OPTIONS = ("velocity_estimate", "encoder_counts", "encoder_noise", "encoder_seed",
                  "velocity_cutoff")
#: Format tag of the inputs a ``simulate`` run records (what ``--from`` reads).
SIMULATE_FORMAT = "pinfivebar.simulate/1"
#: Format tag of the inputs a ``sweep`` records (what ``sweep --from`` reads).
SWEEP_FORMAT = "pinfivebar.sweep/1"


def resolve_gains(controller: str, *, K: float | None = None, k: float | None = None,
                  kp: float | None = None, kd: float | None = None) -> dict:
    """The controller's gains from the options given (None: not given).

    The PD family (feedback, feedforward, pd+gravity) takes the tutorial's form,
    ``tau = K (e + k e_dot)`` (kp = K [N m/rad], kd = k K [N m s/rad]; default the
    tutorial's K = 0.02, k = 100 s), or kp and kd directly (a missing one is the
    tutorial's). Computed torque takes kp [1/s^2] and kd [1/s] of its error dynamics,
    by default critically damped at :data:`CT_NATURAL_FREQUENCY`.

    Returns:
        ``{"kp", "kd", "units", "K", "k"}`` (K and k None unless the tutorial's form is
        used).

    Raises:
        InvalidInputError: If both forms are given, or K/k for computed torque.
    """
    tutorial_form = K is not None or k is not None
    direct = kp is not None or kd is not None
    if tutorial_form and direct:
        raise InvalidInputError(
            "give the gains as --K/--k (the tutorial's form: kp = K, kd = k K) or as "
            "--kp/--kd, not both")
    if controller == ComputedTorqueController.name:
        if tutorial_form:
            raise InvalidInputError(
                "--K/--k are the tutorial's PD gains; computed-torque takes --kp [1/s^2] and "
                f"--kd [1/s] (default: omega_n = {CT_NATURAL_FREQUENCY:g} rad/s, critically "
                f"damped: --kp {CT_NATURAL_FREQUENCY ** 2:g} --kd {2 * CT_NATURAL_FREQUENCY:g})")
        w = CT_NATURAL_FREQUENCY
        return {"kp": w * w if kp is None else kp, "kd": 2.0 * w if kd is None else kd,
                "units": {"kp": "1/s^2", "kd": "1/s"}, "K": None, "k": None}
    units = {"kp": "N m/rad", "kd": "N m s/rad"}
    if direct:
        return {"kp": TUTORIAL_K if kp is None else kp,
                "kd": TUTORIAL_K * TUTORIAL_k if kd is None else kd,
                "units": units, "K": None, "k": None}
    K = TUTORIAL_K if K is None else K
    k = TUTORIAL_k if k is None else k
    return {"kp": K, "kd": K * k, "units": units, "K": K, "k": k}


def simulate_kwargs(args, dt: float) -> dict:
    """Keyword arguments of :func:`~pinfivebar.simulate` from the loop options, resolved.

    This is the one place where the command line's loop options become ``simulate``'s
    arguments (``sweep`` hands the same ones to ``gain_sweep``, the control period
    aside): an option added to ``simulate`` (a velocity estimate, say) gets its argument
    in :func:`~pinfivebar.apps.cli_options.add_loop_options` (default None), its default
    in :data:`~pinfivebar.io.provenance.LOOP_DEFAULTS` and its line here; ``simulate``
    then records it in ``summary.json`` and ``--from`` reads it back
    (:data:`~pinfivebar.apps.cli.RECORDED` lists every key of ``LOOP_DEFAULTS``), with
    nothing else to change.

    Args:
        args: The parsed options (None where not given).
        dt: The integration step [s].
    """
    def value(name: str):
        given = getattr(args, name, None)
        return LOOP_DEFAULTS[name] if given is None else given

    limit = value("torque_limit")
    if limit is not None:
        limit = [math.inf if t is None else float(t) for t in limit]
        limit = limit[0] if len(limit) == 1 else limit
    period = value("control_period")
    return {"dt": dt, "control_period": dt if period is None else period,
            "control_delay": value("control_delay"), "saturate": value("saturate"),
            "torque_limit": limit, "integrator": value("integrator"),
            **{name: value(name) for name in SENSOR_OPTIONS}}


def split_loop(loop: dict) -> tuple[dict, dict]:
    """The loop options as (``simulate`` arguments, controller arguments).

    :func:`simulate_kwargs` keeps them plain (numbers and strings, recorded in
    ``summary.json`` as they are); this turns the encoder options into ``simulate``'s
    ``sensor`` (an :class:`~pinfivebar.EncoderModel`, or None without
    ``--encoder-counts``) and the velocity estimate into the controller's argument.

    Raises:
        InvalidInputError: On encoder options without ``--encoder-counts``, or bad values.
    """
    from ..simulation.sensors import EncoderModel

    simulate_args = {k: v for k, v in loop.items() if k not in SENSOR_OPTIONS}
    counts = loop.get("encoder_counts")
    if counts is None:
        extra = [f"--{n.replace('_', '-')}" for n in ("encoder_noise", "velocity_cutoff")
                 if loop.get(n) not in (None, LOOP_DEFAULTS[n])]
        if extra:
            raise InvalidInputError(f"{' and '.join(extra)} need --encoder-counts (the "
                                    "encoder's counts per revolution)")
        sensor = None
    else:
        sensor = EncoderModel(int(counts), noise_std=loop.get("encoder_noise", 0.0),
                              seed=loop.get("encoder_seed", 0),
                              velocity_cutoff=loop.get("velocity_cutoff"))
    simulate_args["sensor"] = sensor
    return simulate_args, {"velocity_estimate": loop.get("velocity_estimate", "measured")}


def read_simulate_inputs(path: str | os.PathLike) -> dict:
    """The ``"inputs"`` a ``simulate`` run recorded in its ``summary.json``.

    Raises:
        InvalidInputError: If the file cannot be read, is not JSON, or is not the summary
            of a ``simulate`` run (saying what it is when it is another run's).
    """
    return read_recorded_inputs(path, SIMULATE_FORMAT)


def read_recorded_inputs(path: str | os.PathLike, tag: str) -> dict:
    """The ``"inputs"`` of format ``tag`` a run recorded in its ``summary.json``.

    Args:
        path: The ``summary.json``.
        tag: The format expected, :data:`SIMULATE_FORMAT` or :data:`SWEEP_FORMAT`.

    Raises:
        InvalidInputError: If the file cannot be read, is not JSON, is not the summary of
            a run of that command (saying what it is when it is another run's), or was
            written before the command recorded its arguments.
    """
    command = tag.split(".")[1].split("/")[0]
    try:
        text = Path(path).read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise InvalidInputError(f"--from {path} is not JSON (not UTF-8 text)") from exc
    except OSError as exc:
        raise InvalidInputError(f"cannot read --from {path}: {exc.strerror}") from exc
    try:
        content = json.loads(text)
    except ValueError as exc:
        raise InvalidInputError(f"--from {path} is not JSON: {exc}") from exc
    inputs = content.get("inputs") if isinstance(content, dict) else None
    found = inputs.get("format") if isinstance(inputs, dict) else None
    robot = inputs.get("robot") if isinstance(inputs, dict) else None
    expected = (f"--from reads the summary.json of a {command} run (inputs of format "
                f"{tag!r})")
    if found != tag or not isinstance(inputs, dict):
        what = (f"the summary of a pinfivebar {found.split('.')[1].split('/')[0]} run"
                if isinstance(found, str) and found.startswith("pinfivebar.") and "/" in found
                else "not a pinfivebar summary")
        raise InvalidInputError(f"--from {path} is {what}; {expected}")
    if not isinstance(robot, dict) or not isinstance(robot.get("files_sha256"), dict):
        raise InvalidInputError(
            f"--from {path} is an incomplete summary of a pinfivebar {command} run (its "
            "robot's files are not recorded); " + expected)
    if not isinstance(inputs.get("arguments"), dict):
        raise InvalidInputError(
            f"--from {path} is the summary of a pinfivebar {command} run written before "
            f"{command} recorded its arguments: run it again to replay it")
    return inputs


def prepare_output_folder(out: Path, writes: Iterable[str], known: Iterable[str],
                          force: bool) -> list[str]:
    """Check ``out`` before a run: nothing in it may pass for an output of this run.

    The folder may be new, empty, or hold only files this run rewrites. Anything else is
    refused, unless ``force``: then the earlier pinfivebar outputs among them (regular
    files or links named as in ``known``) are deleted, and other entries (files of
    their own, folders) are left as they are; nothing outside ``out`` is touched.

    Args:
        out: The output folder.
        writes: Names of the files this run writes in it.
        known: Names of the files any pinfivebar run writes in an output folder.
        force: Delete the earlier outputs instead of refusing.

    Returns:
        The names deleted.

    Raises:
        OutputPathError: If ``out`` is not a folder, or holds entries this run would not
            write and ``force`` is false.
    """
    check_destination(out / "summary.json")  # a folder, or nothing yet
    if not out.is_dir():
        return []
    writes, known = set(writes), set(known)
    stale = sorted(name for name in os.listdir(out) if name not in writes)
    if not stale:
        return []
    if not force:
        shown = ", ".join(stale[:5]) + (f" and {len(stale) - 5} more" if len(stale) > 5 else "")
        raise OutputPathError(
            f"--out {out} holds {len(stale)} entries this run would not write ({shown}); "
            "choose a new or empty folder, or give --force to delete the earlier pinfivebar "
            "outputs among them", out)
    deleted = []
    for name in stale:
        mode = os.lstat(out / name).st_mode
        if name in known and (stat.S_ISREG(mode) or stat.S_ISLNK(mode)):
            os.unlink(out / name)
            deleted.append(name)
    return deleted
