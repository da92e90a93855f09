"""Saved results: what ``SimulationResult.load`` refuses, and the robot stored in a result.

A damaged or foreign file, or a field of the wrong type or shape, must be a
``RobotFileError`` naming the file, the field and what is valid. A result carries the
robot it was simulated on (the text of its files, its gravity and modes), so the robot
rebuilt from a result whose files were deleted is checked here against the geometry
that wrote those files.
"""

from __future__ import annotations

import json
import re
import shutil

import numpy as np
import pytest

import pinfivebar
from pinfivebar import FiveBarGeometry, SimulationResult
from pinfivebar.control.controllers import PDController
from pinfivebar.control.planner import minimum_jerk
from pinfivebar.exceptions import InvalidInputError, OutputPathError, RobotFileError
from pinfivebar.io.record import RobotRecord

pytestmark = pytest.mark.usefixtures("backend")  # every test here loads a robot

START, GOAL = (0.273, 0.273), (0.073, 0.173)  # [m], the tutorial's reach


@pytest.fixture(scope="module")
def saved(tutorial_robot, tmp_path_factory):
    """A short tutorial run and the file it was saved to."""
    result = pinfivebar.simulate(tutorial_robot, PDController(minimum_jerk(START, GOAL, 0.2),
                                                              0.02, 2.0))
    path = result.save(tmp_path_factory.mktemp("saved") / "run.npz")
    return result, path


def rewrite(path, tmp_path, drop=(), **changes):
    """A copy of the saved result at ``path`` with fields changed or dropped."""
    with np.load(path) as npz:
        arrays = {k: npz[k] for k in npz.files if k not in drop}
    arrays.update(changes)
    out = tmp_path / "changed.npz"
    np.savez(out, **arrays)
    return out


def test_round_trip_keeps_every_field(saved):
    result, path = saved
    back = SimulationResult.load(path)
    for name, value in vars(result).items():
        if isinstance(value, np.ndarray):
            np.testing.assert_array_equal(getattr(back, name), value)
            assert getattr(back, name).dtype == value.dtype
        elif isinstance(value, float) and np.isnan(value):
            assert np.isnan(getattr(back, name))
        else:
            assert getattr(back, name) == value, name


def test_result_saved_before_robot_records_still_loads(saved, tmp_path):
    result, path = saved
    old = SimulationResult.load(rewrite(path, tmp_path, drop=("robot_record",)))
    assert old.robot_record == ""
    np.testing.assert_array_equal(old.q_full, result.q_full)
    np.testing.assert_array_equal(old.v_full, result.v_full)


def test_result_saved_before_tree_speeds_loads_without_them(saved, tmp_path):
    """A result saved before ``v_full`` existed loads with an empty one."""
    result, path = saved
    assert result.v_full.shape == (N, 4)
    assert SimulationResult.load(rewrite(path, tmp_path, drop=("v_full",))).v_full.shape == (0, 0)


N = 201  # samples of the saved 0.2 s run at 1 ms


@pytest.mark.parametrize(("changes", "message"), [
    ({"t": np.array("garbage")},
     "t must be a non-empty vector of times [s], shape (N,), got 'garbage' (<U7)"),
    ({"t": np.zeros((3, 3))},
     "t must be a non-empty vector of times [s], shape (N,), got a float64 array of shape "
     "(3, 3)"),
    ({"t": np.array([], dtype=float)},
     "t must be a non-empty vector of times [s], shape (N,), got a float64 array of shape (0,)"),
    ({"t": np.linspace(1.0, 0.0, N)}, "t must be finite, non-decreasing times [s]"),
    ({"t": np.full(N, np.nan)}, "t must be finite, non-decreasing times [s]"),
    ({"q": np.zeros((5, 2))},
     f"q must be an array of shape (N, n) with N = {N} (the samples of t) and n >= 1 motors, "
     "got a float64 array of shape (5, 2)"),
    ({"q_full": np.zeros((N, 1))},
     f"q_full must be an array of shape (N, nq) with N = {N} (the samples of t) and nq >= n "
     "= 2 (the motors of q), got a float64 array of shape (201, 1)"),
    ({"x": np.zeros((N, 3))},
     f"x must be an array of real numbers of shape (N, 2) = ({N}, 2)"),
    ({"v_full": np.zeros((N, 2))},
     f"v_full must be an array of real numbers of shape (N, nv) = ({N}, 4) (the samples of "
     "t, the tree speeds) or (0, 0), got a float64 array of shape (201, 2)"),
    ({"v": np.full((N, 2), "a")}, f"v must be an array of real numbers of shape (N, n) = ({N}, 2)"),
    ({"saturated": np.zeros((N, 2))},
     f"saturated must be an array of booleans of shape (N, n) = ({N}, 2)"),
    ({"closure_residual": np.zeros(N + 1)},
     f"closure_residual must be an array of real numbers of shape (N,) = ({N},)"),
    ({"dt": np.array("fast")}, "dt must be a real number, got 'fast' (<U4)"),
    ({"dt": np.array(-1e-3)}, "dt must be a finite number > 0 [s], got -0.001 (float64)"),
    ({"control_period": np.array(np.inf)},
     "control_period must be a finite number > 0 [s], got inf (float64)"),
    ({"status": np.array(3)}, "status must be a string, got 3 (int64)"),
    ({"status": np.array("fine")},
     "status must be one of ['ok', 'saturated', 'unstable', 'diverged'], got 'fine' (<U4)"),
    ({"controller": np.array(["a", "b"])}, "controller must be a string, got a <U1 array"),
    ({"robot_record": np.array("{not json")}, "the stored robot record is not valid JSON"),
    ({"robot_record": np.array('{"format": "other"}')},
     "the stored robot record has format 'other'; valid: 'pinfivebar.robot_record/1'"),
])
def test_load_refuses_a_field_of_the_wrong_type_or_shape(saved, tmp_path, changes, message):
    _, path = saved
    bad = rewrite(path, tmp_path, **changes)
    with pytest.raises(RobotFileError) as info:
        SimulationResult.load(bad)
    assert str(info.value).startswith(f"{bad} is not a valid saved SimulationResult: ")
    assert message in str(info.value)


def with_bad_sample(array, row, value, column=None):
    """A copy of ``array`` with ``value`` at ``row`` (and every later row if ``column`` is
    None, as a run that went on after its state became NaN)."""
    out = np.array(array, dtype=float)
    if column is None:
        out[row:] = value
    else:
        out[row, column] = value
    return out


@pytest.mark.parametrize(("name", "row", "value", "column", "shown"), [
    ("q", 100, np.nan, None, "[nan, nan]"),
    ("tau", 5, np.inf, 0, None),
    ("v", 0, -np.inf, 1, None),
    ("tau_commanded", 200, np.nan, 1, None),
    ("q_full", 42, np.nan, 3, None),
    ("closure_residual", 7, np.inf, None, "inf"),
    ("q_desired", 150, np.nan, 0, None),
    ("x", 150, np.nan, 0, None),  # a five-bar's endpoint is NaN nowhere
])
def test_load_refuses_non_finite_values_naming_the_field_and_sample(saved, tmp_path, name, row,
                                                                    value, column, shown):
    """A NaN from sample 100 on, or an inf torque, used to load with status 'ok'."""
    result, path = saved
    changed = with_bad_sample(getattr(result, name), row, value, column)
    if shown is None:
        shown = str(changed[row].tolist())
    bad = rewrite(path, tmp_path, **{name: changed})
    expected = ("finite numbers, or NaN throughout (a robot without an endpoint)"
                if name == "x" else "finite numbers")
    with pytest.raises(RobotFileError, match="^" + re.escape(
            f"{bad} is not a valid saved SimulationResult: {name} must be {expected} (a "
            f"simulated run stops at its first non-finite value), got {shown} at sample {row} "
            f"of {N} (t = {row * 1e-3:.6g} s)") + "$"):
        SimulationResult.load(bad)


@pytest.mark.parametrize(("changes", "message"), [
    ({"status": np.array("ok"), "diverged_at": np.array(0.1)},
     "diverged_at must be NaN for a run whose status is 'ok' (only a diverged run stops "
     "early), got 0.1"),
    ({"status": np.array("diverged")},
     "diverged_at must be a time of t ([0, 0.2] s) for a diverged run, got nan"),
    ({"status": np.array("diverged"), "diverged_at": np.array(5.0)},
     "diverged_at must be a time of t ([0, 0.2] s) for a diverged run, got 5.0"),
])
def test_load_refuses_a_divergence_time_that_does_not_fit_the_status(saved, tmp_path, changes,
                                                                     message):
    _, path = saved
    bad = rewrite(path, tmp_path, **changes)
    with pytest.raises(RobotFileError, match=re.escape(message) + "$"):
        SimulationResult.load(bad)


def test_load_refuses_arrays_for_another_robot_than_the_stored_one(saved, tmp_path):
    """Arrays for 3 motors and 6 tree coordinates, consistent with each other, beside the
    stored tutorial robot (2 motors, 4 joints) used to load."""
    result, path = saved
    wider = {name: np.hstack([getattr(result, name), getattr(result, name)[:, :1]])
             for name in ("q", "v", "tau", "tau_commanded", "saturated", "q_desired",
                          "v_desired")}
    wider["q_full"] = np.hstack([result.q_full, result.q_full[:, :2]])
    wider["v_full"] = np.hstack([result.v_full, result.v_full[:, :2]])
    wider["q_measured"] = wider["v_measured"] = np.empty((0, 3))  # no sensor
    bad = rewrite(path, tmp_path, **wider)
    with pytest.raises(RobotFileError, match="^" + re.escape(
            f"{bad} is not a valid saved SimulationResult: its arrays have n = 3 motors (q) "
            "and nq = 6 tree coordinates (q_full), but its stored robot 'fivebar.urdf' has "
            "n = 2 and nq = 4") + "$"):
        SimulationResult.load(bad)
    # Without the stored robot (a result saved before records) the arrays alone agree.
    assert SimulationResult.load(rewrite(path, tmp_path, drop=("robot_record",),
                                         **wider)).q.shape == (N, 3)


class NaNAfter(PDController):
    """A PD whose command becomes NaN at t = 0.1 s: the run diverges there."""

    def torque(self, t, q, v):  # noqa: D102
        return np.full(2, np.nan) if t >= 0.1 - 1e-12 else super().torque(t, q, v)


def test_a_diverged_run_and_a_serial_robots_run_load_as_saved(tutorial_robot, tmp_path):
    """What simulate writes is what load accepts: a diverged run (cut at its failure) and a
    serial robot's (its endpoint NaN throughout)."""
    diverged = pinfivebar.simulate(tutorial_robot, NaNAfter(minimum_jerk(START, GOAL, 0.2),
                                                            0.02, 2.0))
    assert diverged.status == "diverged" and diverged.diverged_at == pytest.approx(0.1)
    geometry = FiveBarGeometry.dextar()
    tree = tmp_path / "tree" / "tree.urdf"
    tree.parent.mkdir()
    tree.write_text(geometry.urdf_string())  # no sidecar: the open tree, every joint a motor
    with pytest.warns(UserWarning):
        serial = pinfivebar.load_robot(tree)
    reference = minimum_jerk(np.zeros(serial.n_motors), np.full(serial.n_motors, 0.1), 0.05,
                             space="joint")
    run = pinfivebar.simulate(serial, PDController(reference, 1.0, 0.1))
    assert np.all(np.isnan(run.x))
    for result in (diverged, run):
        back = SimulationResult.load(result.save(tmp_path / f"{result.status}.npz"))
        np.testing.assert_array_equal(back.q, result.q)
        assert back.status == result.status


def test_load_refuses_a_file_without_a_field(saved, tmp_path):
    _, path = saved
    bad = rewrite(path, tmp_path, drop=("q", "dt"))
    with pytest.raises(RobotFileError, match=re.escape(
            f"{bad} is not a saved pinfivebar SimulationResult: it lacks ['q', 'dt']")):
        SimulationResult.load(bad)


def test_load_refuses_an_empty_file(tmp_path):
    empty = tmp_path / "empty.npz"
    empty.touch()
    with pytest.raises(RobotFileError, match=r"empty\.npz is empty \(0 bytes\), not a saved "
                                             r"result \(\.npz file\)$"):
        SimulationResult.load(empty)


def test_load_refuses_a_npy_array(tmp_path):
    path = tmp_path / "a.npy"
    np.save(path, np.arange(3.0))
    with pytest.raises(RobotFileError, match=r"a\.npy holds a single array \(a \.npy file\), "
                                             r"not a saved result"):
        SimulationResult.load(path)


@pytest.mark.parametrize("fraction", [0.01, 0.1, 0.5, 0.9, 0.999])
def test_load_refuses_a_truncated_file(saved, tmp_path, fraction):
    _, path = saved
    data = path.read_bytes()
    cut = tmp_path / "cut.npz"
    cut.write_bytes(data[: int(len(data) * fraction)])
    with pytest.raises(RobotFileError, match=r"cut\.npz \(\d+ bytes\) is not a readable \.npz "
                                             r"archive \(truncated, corrupted or of another "
                                             r"format\): "):
        SimulationResult.load(cut)


def test_load_of_a_corrupted_file_refuses_or_returns_the_same_result(saved, tmp_path, rng):
    """A flipped byte is caught (CRC, zip structure, header) unless it changed nothing read."""
    result, path = saved
    data = path.read_bytes()
    refused = 0
    for position in rng.integers(0, len(data), 60):
        damaged = bytearray(data)
        damaged[position] ^= 0xFF
        bad = tmp_path / "bad.npz"
        bad.write_bytes(bytes(damaged))
        try:
            back = SimulationResult.load(bad)
        except RobotFileError:
            refused += 1
        else:  # e.g. a byte of the zip's modification time
            np.testing.assert_array_equal(back.q_full, result.q_full)
            assert back.robot_record == result.robot_record
    assert refused > 40


def test_load_refuses_text_a_directory_a_missing_file_and_non_paths(tmp_path):
    text = tmp_path / "notes.npz"
    text.write_text("not a zip")
    with pytest.raises(RobotFileError, match=r"is not a readable \.npz archive"):
        SimulationResult.load(text)
    with pytest.raises(RobotFileError, match=r"is a directory, not a saved result \(\.npz "
                                             r"file\)$"):
        SimulationResult.load(tmp_path)
    with pytest.raises(RobotFileError, match=r"^result file not found: .*missing\.npz$"):
        SimulationResult.load(tmp_path / "missing.npz")
    for value in (None, 3, ["a.npz"]):
        with pytest.raises(InvalidInputError, match=re.escape(
                f"path must be a file path (str or os.PathLike), got {value!r}")):
            SimulationResult.load(value)


def test_save_onto_a_directory_or_under_a_file_is_refused(saved, tmp_path):
    result, path = saved
    with pytest.raises(OutputPathError, match=r"it is a directory"):
        result.save(tmp_path)
    with pytest.raises(OutputPathError, match=r"run\.npz is a file, not a folder$"):
        result.save(path / "x.npz")
    with pytest.raises(OutputPathError, match=r"must be a file path .* got None$"):
        result.save(None)


def test_write_urdf_onto_a_directory_or_under_a_file_is_refused(tmp_path):
    geometry = FiveBarGeometry.tutorial()
    (tmp_path / "robot.urdf").mkdir()
    with pytest.raises(OutputPathError, match=r"robot\.urdf: it is a directory"):
        geometry.write_urdf(tmp_path / "robot.urdf")
    (tmp_path / "file.txt").write_text("kept")
    with pytest.raises(OutputPathError, match=r"file\.txt is a file, not a folder$"):
        geometry.write_urdf(tmp_path / "file.txt" / "robot.urdf")
    assert (tmp_path / "file.txt").read_text() == "kept"


# ---------------------------------------------------------------- the stored robot
@pytest.fixture
def dextar_run(tmp_path):
    """A DexTAR run mounted vertically (gravity given at load, along -y), its files deleted.

    The URDF and sidecar are written to a folder that is removed after the run, so the
    result must carry the robot itself.
    """
    folder = tmp_path / "robot_files"
    urdf = FiveBarGeometry.dextar().write_urdf(folder / "dextar.urdf")
    robot = pinfivebar.load_robot(urdf, gravity=(0.0, -9.81, 0.0))
    start = np.array([0.0, 0.25])
    result = pinfivebar.simulate(robot, PDController(minimum_jerk(start, start + [0.05, 0.03],
                                                                  0.2), 0.5, 0.05))
    saved = result.save(tmp_path / "moved" / "run.npz")
    shutil.rmtree(folder)
    return SimulationResult.load(saved), robot


def test_result_carries_its_robot_after_the_files_are_deleted(dextar_run, tmp_path):
    result, original = dextar_run
    geometry = FiveBarGeometry.dextar()
    assert not original.source.exists()
    rebuilt = RobotRecord.from_json(result.robot_record).build(tmp_path / "rebuilt")
    left, right = rebuilt.legs
    assert (left.proximal, left.distal, right.proximal, right.distal) == pytest.approx(
        (geometry.proximal_left.length, geometry.distal_left.length,
         geometry.proximal_right.length, geometry.distal_right.length), abs=1e-12)
    assert np.hypot(*np.subtract(right.motor, left.motor)) == pytest.approx(
        geometry.base_separation, abs=1e-12)
    np.testing.assert_array_equal(rebuilt.model.gravity.linear, [0.0, -9.81, 0.0])
    assert (rebuilt.working_mode, rebuilt.assembly_mode) == ("+-", "+")
    assert rebuilt.settings == original.settings
    # The result's states close the rebuilt robot's loop (to the projection threshold,
    # 1e-12 m, plus one step's drift: the weak PD lets the robot fall through its type 2
    # singularities, where it moves fast).
    for q_full in result.q_full[:: max(1, len(result.t) // 20)]:
        assert rebuilt.closure_residual(q_full) < 1e-11


def test_record_keeps_modes_and_an_explicit_sidecar(tmp_path):
    """A sidecar of another name and other modes: the record rebuilds the same robot."""
    geometry = FiveBarGeometry.dextar()
    urdf = geometry.write_urdf(tmp_path / "a" / "dextar.urdf")
    other = tmp_path / "a" / "closure_for_dextar.yaml"
    (tmp_path / "a" / "dextar.yaml").rename(other)
    robot = pinfivebar.load_robot(urdf, sidecar=other, working_mode="-+", assembly_mode="-")
    rebuilt = RobotRecord.of(robot).build(tmp_path / "b")
    assert (rebuilt.working_mode, rebuilt.assembly_mode) == ("-+", "-")
    assert rebuilt.closure_frames == robot.closure_frames
    assert rebuilt.motor_joints == robot.motor_joints
    q = robot.inverse_kinematics([0.02, 0.2])
    np.testing.assert_allclose(rebuilt.inverse_kinematics([0.02, 0.2]), q, atol=1e-12)
    np.testing.assert_allclose(rebuilt.full_configuration(q), robot.full_configuration(q),
                               atol=1e-12)


def test_record_of_a_robot_without_a_file_is_empty(tutorial_robot):
    bare = pinfivebar.Robot(tutorial_robot.model, tutorial_robot.motor_joints,
                            tutorial_robot.closure_frames)
    assert RobotRecord.of(bare) is None
    result = pinfivebar.simulate(bare, PDController(minimum_jerk(START, GOAL, 0.05), 0.02, 2.0))
    assert result.robot_record == ""


def test_record_with_missing_or_bad_entries_is_refused(tmp_path):
    good = {"format": "pinfivebar.robot_record/1", "file_name": "a.urdf", "file_text": "",
            "sidecar_text": "", "gravity": [0.0, 0.0, -9.81], "working_mode": "+-",
            "assembly_mode": "+", "settings": {}}
    record = RobotRecord.from_json(json.dumps(good))
    assert record.gravity == (0.0, 0.0, -9.81)
    with pytest.raises(RobotFileError, match=r"lacks \['gravity'\]"):
        RobotRecord.from_json(json.dumps({k: v for k, v in good.items() if k != "gravity"}))
    with pytest.raises(RobotFileError, match=r"has invalid \['gravity'\]: .* 3 finite numbers"):
        RobotRecord.from_json(json.dumps({**good, "gravity": [0, 0, None]}))
    with pytest.raises(RobotFileError, match=r"has invalid \['file_text'\]"):
        RobotRecord.from_json(json.dumps({**good, "file_text": 3}))
    with pytest.raises(RobotFileError, match=r"does not load: "):
        RobotRecord.from_json(json.dumps({**good, "file_text": "<robot"})).build(tmp_path)


def test_record_of_an_mjcf_robot_rebuilds_it(tmp_path):
    geometry = FiveBarGeometry.dextar()
    path = pinfivebar.write_mjcf(geometry, tmp_path / "a" / "dextar.xml")
    robot = pinfivebar.load_robot(path, gravity=(0.0, -9.81, 0.0))
    record = RobotRecord.of(robot)
    assert record.file_name == "dextar.xml" and record.sidecar_text == ""
    shutil.rmtree(tmp_path / "a")
    rebuilt = record.build(tmp_path / "b")
    left, right = rebuilt.legs
    assert (left.proximal, left.distal) == pytest.approx(
        (geometry.proximal_left.length, geometry.distal_left.length), abs=1e-12)
    np.testing.assert_array_equal(rebuilt.model.gravity.linear, [0.0, -9.81, 0.0])
    q = robot.inverse_kinematics([0.02, 0.2])
    np.testing.assert_allclose(rebuilt.full_configuration(q), robot.full_configuration(q),
                               atol=1e-12)


try:
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st
except ImportError:  # pragma: no cover
    given = None

if given is not None:
    @settings(max_examples=60, deadline=None,
              suppress_health_check=[HealthCheck.function_scoped_fixture])
    @given(data=st.binary(max_size=2000))
    def test_load_of_arbitrary_bytes_is_a_robot_file_error(tmp_path, data):
        path = tmp_path / "any.npz"
        path.write_bytes(data)
        with pytest.raises(RobotFileError):
            SimulationResult.load(path)

    @settings(max_examples=40, deadline=None,
              suppress_health_check=[HealthCheck.function_scoped_fixture])
    @given(cut=st.integers(min_value=0), flips=st.lists(st.integers(min_value=0), max_size=3))
    def test_damaged_saved_result_is_refused_or_unchanged(saved, tmp_path, cut, flips):
        result, path = saved
        data = bytearray(path.read_bytes())
        for position in flips:
            data[position % len(data)] ^= 0x5A
        data = data[: len(data) - cut % len(data)] if cut % 3 else data
        bad = tmp_path / "damaged.npz"
        bad.write_bytes(bytes(data))
        try:
            back = SimulationResult.load(bad)
        except RobotFileError:
            return
        np.testing.assert_array_equal(back.q_full, result.q_full)
        np.testing.assert_array_equal(back.t, result.t)
