"""The tutorial's Question 2 run end to end, checked against its closed forms."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from pinfivebar import SimulationResult
from pinfivebar.simulation.sweep import SerialExecutor
from pinfivebar.tutorial import run_tutorial, tutorial_reference

#: Every test here reads one whole tutorial run (tens of seconds per backend).
pytestmark = pytest.mark.slow

FILES = ("joint_angles.png", "endpoint_xy.png", "endpoint_path.png", "gain_sweep.png",
         "summary.json", "feedback.npz", "feedforward.npz", "replay_joint_angles.png",
         "replay_endpoint_xy.png", "replay_endpoint_path.png", "replay_vs_accurate.png",
         "feedforward_errors.png", "onset_table.json", "onset_table.md")
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
REPO = Path(__file__).resolve().parents[2]


def tutorial_ik_deg(x, y, length=0.2):
    """The tutorial's IK in degrees: A = atan2(y, x), B = acos(|x| / 2l), (A + B, A - B)."""
    a = math.atan2(y, x)
    b = math.acos(math.hypot(x, y) / (2 * length))
    return math.degrees(a + b), math.degrees(a - b)


@pytest.fixture(scope="module")
def tutorial_run(tmp_path_factory, backend):
    """One run of the tutorial with a 3-gain sweep, no scene: (folder, result)."""
    out = tmp_path_factory.mktemp("tutorial")
    return out, run_tutorial(out, gains=(0.01, 0.02, 0.05), scene=False,
                             executor=SerialExecutor())


def test_writes_every_file(tutorial_run):
    """Figures, summary and both results are written, and nothing else is claimed."""
    out, result = tutorial_run
    for name in FILES:
        path = out / name
        assert path.is_file() and path.stat().st_size > 0, name
        if name.endswith(".png"):
            assert path.read_bytes()[:8] == PNG_SIGNATURE, name
    assert not (out / "scene.html").exists()
    assert {p.name for p in result.files.values()} == set(FILES)
    assert all(p.parent == out for p in result.files.values())


def test_summary_start_angles_are_the_tutorial_ik(tutorial_run):
    """The start angles are the IK of (0.273, 0.273) m: about 60.16 and 29.84 deg."""
    out, result = tutorial_run
    summary = json.loads((out / "summary.json").read_text())
    want = tutorial_ik_deg(0.273, 0.273)
    np.testing.assert_allclose(summary["start_angles_deg"], want, atol=1e-9)
    np.testing.assert_allclose(want, (60.16, 29.84), atol=0.01)
    assert summary["start_endpoint_m"] == [0.273, 0.273]
    assert summary["gains"]["kp_N_m_per_rad"] == 0.02
    assert summary["gains"]["kd_N_m_s_per_rad"] == pytest.approx(2.0)


def test_feedforward_beats_feedback(tutorial_run):
    """Feedforward's error is far below feedback's; the summary says by how much."""
    out, result = tutorial_run
    summary = json.loads((out / "summary.json").read_text())
    fb = summary["controllers"]["feedback"]
    ff = summary["controllers"]["feedforward"]
    assert fb["status"] == ff["status"] == "ok"
    assert ff["max_endpoint_error_m"] < fb["max_endpoint_error_m"]
    assert ff["rms_endpoint_error_m"] < fb["rms_endpoint_error_m"]
    assert summary["feedforward_improvement_factor"] == pytest.approx(
        fb["max_endpoint_error_m"] / ff["max_endpoint_error_m"])
    assert summary["feedforward_improvement_factor"] > 100
    # The saved results are the ones summarised.
    for name in ("feedback", "feedforward"):
        saved = SimulationResult.load(out / f"{name}.npz")
        err = np.linalg.norm(saved.x - saved.x_desired, axis=1)
        assert summary["controllers"][name]["max_endpoint_error_m"] == pytest.approx(err.max())
        np.testing.assert_allclose(saved.x_desired, tutorial_reference().sample(saved.t).position,
                                   atol=1e-15)


def test_thresholds_present_and_consistent(tutorial_run):
    """Both velocity estimates have a predicted and a simulated 100 Hz threshold."""
    out, result = tutorial_run
    sampled = json.loads((out / "summary.json").read_text())["sampled_loop"]
    assert sampled["control_period_s"] == 0.01
    alpha = 2 * 1.0 * 0.1**2 + 1.0 * 0.2**2 + 2 * 0.01
    q_l, q_r = np.radians(tutorial_ik_deg(0.273, 0.273))
    lam_min = alpha - abs(2 * 1.0 * 0.2 * 0.1 * math.cos(q_r - q_l))
    assert min(sampled["mass_matrix_eigenvalues_at_start_kg_m2"]) == pytest.approx(lam_min)
    for estimate in ("measured", "backward_difference"):
        th = sampled["thresholds"][estimate]
        predicted, simulated = th["predicted_threshold_K"], th["simulated_threshold_K"]
        assert math.isfinite(predicted) and math.isfinite(simulated)
        assert simulated == pytest.approx(predicted, rel=0.02)
    assert sampled["thresholds"]["measured"]["predicted_threshold_K"] == pytest.approx(
        2 * lam_min / (100 * 0.01), rel=1e-3)
    # No swept gain (<= 0.05) reaches the threshold (~0.09): nothing diverged, and strict
    # JSON says so with null (no bare NaN).
    assert sampled["smallest_diverging_K_in_reach_sweep"] is None
    assert all(r.status == "ok" for r in result.sweep.rows)


def test_sweep_covers_the_gains(tutorial_run):
    """The sweep ran both controllers, continuous and 100 Hz, at the gains asked for."""
    _, result = tutorial_run
    for controller in ("feedback", "feedforward"):
        for period in (0.0, 0.01):
            rows = result.sweep.select(controller, period)
            assert [r.gain for r in rows] == [0.01, 0.02, 0.05]
    errors = [r.max_error for r in result.sweep.select("feedback", 0.0)]
    assert errors[0] > errors[1] > errors[2]


def test_validation_numbers(tutorial_run):
    """The summary's check of Pinocchio against alpha/beta/gamma is at round-off."""
    out, _ = tutorial_run
    validation = json.loads((out / "summary.json").read_text())["validation"]
    assert validation["max_abs_H_difference_kg_m2"] < 1e-12
    assert validation["max_abs_coriolis_difference_N_m"] < 1e-11


def test_summary_json_is_strict_json(tutorial_run):
    """summary.json has no bare NaN or Infinity (a browser's JSON.parse refuses them)."""
    out, _ = tutorial_run

    def refuse(constant):
        raise ValueError(f"bare {constant} in summary.json")

    json.loads((out / "summary.json").read_text(), parse_constant=refuse)


def test_onset_table_against_independent_references(tutorial_run):
    """The onset table's rows agree with the eigenvalue rule and with one another.

    Independent pairs: the replay with its lag (Euler plant, forward difference) and
    simulate with a one-sample delay; the replay without the lag and simulate's 100 Hz
    loop; the eigenvalue rows and the rules 2 lambda_min / (k T), lambda_min / (k T).
    """
    out, result = tutorial_run
    table = json.loads((out / "onset_table.json").read_text())
    assert table == result.summary["worked_solution"]["onset_table"]
    rows = {r["key"]: r for r in table["rows"]}
    alpha = 2 * 1.0 * 0.1**2 + 1.0 * 0.2**2 + 2 * 0.01
    q_l, q_r = np.radians(tutorial_ik_deg(0.273, 0.273))
    lam_min = alpha - abs(2 * 1.0 * 0.2 * 0.1 * math.cos(q_r - q_l))
    assert rows["eigenvalues"]["oscillation_K"] == pytest.approx(2 * lam_min / (100 * 0.01),
                                                                  rel=1e-3)
    assert rows["eigenvalues_delay"]["oscillation_K"] == pytest.approx(lam_min / (100 * 0.01),
                                                                        rel=2e-3)
    rtol = table["bisection_rtol"]
    osc = {key: r["oscillation_K"] for key, r in rows.items()}
    assert osc["replay"] == pytest.approx(osc["simulate_delay"], rel=0.02)
    assert osc["replay_without_speed_lag"] == pytest.approx(osc["simulate"], rel=0.02)
    # On the Euler plant the forward difference is the measured speed of its sample.
    assert osc["replay_without_derivative_one_step_back"] == pytest.approx(osc["replay"],
                                                                          rel=rtol)
    # The reach's onsets lie above the start pose's thresholds (larger lambda_min later on).
    for run, eig in (("simulate", "eigenvalues"), ("simulate_delay", "eigenvalues_delay")):
        assert 1.0 < osc[run] / osc[eig] < 1.15
    for r in table["rows"]:
        if r["method"] == "eigenvalues":
            assert r["divergence_K"] is None
        else:
            assert r["oscillation_K"] <= r["divergence_K"] * (1 + rtol)
    md = (out / "onset_table.md").read_text()
    for r in table["rows"]:
        assert f"| {r['label']} | {r['oscillation_K']:.4f} |" in md


def test_feedforward_errors_explain_the_second_observation(tutorial_run):
    """The replay's feedforward error is one Euler step of the reach, whatever K.

    The reference: ts times the reach's peak speed 1.875 |D| / T, in closed form.
    """
    out, result = tutorial_run
    ff = json.loads((out / "summary.json").read_text())["worked_solution"]["feedforward_errors"]
    lag = 0.01 * 1.875 * math.hypot(0.2, 0.1) / 2.0
    assert ff["euler_lag"] == pytest.approx(lag, rel=1e-5)
    assert ff["replay"] == pytest.approx([lag] * len(ff["gains"]), rel=0.1)
    assert max(ff["replay"]) / min(ff["replay"]) < 1.15
    ratio = max(ff["gains"]) / min(ff["gains"])
    for accurate in (ff["simulate"], ff["simulate_sampled"]):
        assert accurate[0] / accurate[-1] == pytest.approx(ratio, rel=0.2)
        assert max(accurate) < 0.1 * min(ff["replay"])
    replayed = result.summary["worked_solution"]["replay"]
    assert replayed["feedback"]["status"] == replayed["feedforward"]["status"] == "ok"
    assert replayed["feedforward"]["max_endpoint_error_m"] == pytest.approx(
        ff["replay"][ff["gains"].index(0.02)])


def normalised(text: str) -> str:
    """The text with every run of whitespace one space (Markdown's line wrapping undone)."""
    return " ".join(text.split())


def test_one_account_everywhere(tutorial_run):
    """Console, summary, figure, README and docs tell the account of the same numbers.

    The tutorial's K ~ 0.06 lies between the replayed scheme's oscillation and blow-up
    onsets; the accurate 100 Hz loop's threshold is about twice as high; the worked
    solution's lagged speed update acts as a one-sample delay (the replay's onset where
    the delayed loop's are). Once the console led with the 100 Hz threshold, the figure
    showed a delayed threshold without delayed runs, and summary.json called 0.0455
    "near the tutorial's observed K ~ 0.06".
    """
    from pinfivebar.tutorial.account import OBSERVED_K, InstabilityAccount, onset_rows
    from pinfivebar.tutorial.app import gain_sweep_figure
    from pinfivebar.tutorial.replay_outputs import markdown_table, onset_explanation

    out, result = tutorial_run
    summary = json.loads((out / "summary.json").read_text())
    rows = {r["key"]: r for r in summary["worked_solution"]["onset_table"]["rows"]}
    thresholds = summary["sampled_loop"]["thresholds"]
    osc = {key: r["oscillation_K"] for key, r in rows.items()}
    # The story the numbers tell, from the table itself.
    assert osc["replay"] < OBSERVED_K < rows["replay"]["divergence_K"]
    assert osc["eigenvalues_delay"] / osc["eigenvalues"] == pytest.approx(0.5, rel=0.01)
    assert osc["eigenvalues_delay"] < osc["replay"] < osc["simulate_delay"] * 1.01
    # The account's numbers are the table's and the thresholds'.
    numbers = summary["instability"]
    assert numbers["observed_between_onsets"] is True and numbers["lag_is_a_delay"] is True
    assert (numbers["replay_oscillation"], numbers["replay_divergence"]) == (
        osc["replay"], rows["replay"]["divergence_K"])
    assert numbers["replay_without_lag"] == osc["replay_without_speed_lag"]
    assert numbers["threshold"] == pytest.approx(thresholds["measured"]["predicted_threshold_K"],
                                                 rel=1e-9)
    assert numbers["delayed_threshold"] == pytest.approx(
        thresholds["measured_one_sample_delay"]["predicted_threshold_K"], rel=1e-9)
    assert numbers["simulated_threshold"] == thresholds["measured"]["simulated_threshold_K"]
    assert (numbers["reach_oscillation"], numbers["delayed_reach_oscillation"]) == (
        osc["simulate"], osc["simulate_delay"])
    text = numbers["text"]
    for value in (osc["replay"], rows["replay"]["divergence_K"], osc["eigenvalues"],
                  osc["simulate"], osc["eigenvalues_delay"], osc["simulate_delay"]):
        assert f"K = {value:.3g}" in text, value
    assert text.startswith("The tutorial's K ~ 0.06 belongs to its worked solution's own "
                           "scheme")
    assert text in summary["sampled_loop"]["explanation"]
    assert "near the tutorial's observed" not in summary["sampled_loop"]["explanation"]
    # The console leads with the tutorial's K, and gives the same numbers.
    lines = result.console_lines()
    first = next(i for i, line in enumerate(lines) if line.startswith("the tutorial's K ~ 0.06"))
    accurate = next(i for i, line in enumerate(lines)
                    if line.startswith("the accurate 100 Hz loop is unstable above"))
    assert first < accurate
    assert (f"oscillates from K = {osc['replay']:.4f} and blows up from "
            f"K = {rows['replay']['divergence_K']:.4f}") in lines[first]
    assert (f"unstable above K = {osc['eigenvalues_delay']:.4f} (eigenvalues)"
            in lines[first + 1])
    assert (f"unstable above K = {osc['eigenvalues']:.4f} (eigenvalues), "
            f"{thresholds['measured']['simulated_threshold_K']:.4f} (simulation)"
            in lines[accurate])
    # The figure: the delayed runs beside the delayed threshold, the replay, the 0.06.
    account = InstabilityAccount.from_summary(summary)
    ax = gain_sweep_figure(result.sweep, result.delayed, result.replayed, account).axes[0]
    labels = {line.get_label(): line for line in ax.lines}
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert f"100 Hz loop with a one-sample delay: K = {osc['eigenvalues_delay']:.4f} " \
           "(eigenvalues)" in texts
    assert f"100 Hz loop unstable above K = {osc['eigenvalues']:.4f} at the start pose " \
           "(eigenvalues)" in texts
    for name in ("feedback", "feedforward"):
        delayed = labels[f"{name}, 100 Hz, one-sample delay"]
        assert list(delayed.get_xdata()) == [r.gain for r in result.delayed.select(name, 0.01)]
    replayed = next(line for label, line in labels.items()
                    if label.startswith("feedback, worked solution's scheme, replayed"))
    assert f"oscillates from K = {osc['replay']:.4f}" in replayed.get_label()
    assert list(replayed.get_xdata()) == [0.01, 0.02, 0.05]
    assert list(labels["the tutorial: unstable 'around K = 0.06'"].get_xdata()) == [0.06] * 2
    # The replayed sweep agrees with the bisection: ok below the onset, bad above it.
    for row in result.replayed.rows:
        assert (row.status != "ok") == (row.gain >= osc["replay"]), row
        assert (row.status == "diverged") == (row.gain >= rows["replay"]["divergence_K"]), row
    # README and the docs' explanation carry the account, the table and its explanation.
    table = onset_rows(summary["worked_solution"]["onset_table"]["rows"])
    readme = normalised((REPO / "README.md").read_text(encoding="utf-8"))
    page = normalised((REPO / "docs" / "explanations" / "sampled-loop-stability.md"
                       ).read_text(encoding="utf-8"))
    for where, text_in in (("README.md", readme), ("sampled-loop-stability.md", page)):
        assert normalised(account.text()) in text_in, (
            f"{where} does not carry the account; it should read:\n{account.text()}")
    assert markdown_table(table) in (REPO / "README.md").read_text(encoding="utf-8"), (
        f"README.md's onset table is stale; it should read:\n{markdown_table(table)}")
    assert normalised(onset_explanation(table)) in readme, (
        f"README.md's onset explanation is stale; it should read:\n{onset_explanation(table)}")
