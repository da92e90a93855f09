"""The account of the tutorial's instability says what its numbers say, and nothing else.

The numbers here are chosen by the tests (not taken from a run), so each check compares
the words with numbers known in advance: where the tutorial's K lies against the
replay's onsets, whether the replay's onset is the delayed loop's, and every gain the
text and the console lines print.
"""

from __future__ import annotations

import dataclasses
import math

import pytest

from pinfivebar.exceptions import InvalidInputError
from pinfivebar.tutorial.account import OBSERVED_K, InstabilityAccount, console_lines, onset_rows
from pinfivebar.tutorial.onset import OnsetRow

#: Onsets [N m/rad] by key: (oscillation, divergence).
ONSETS = {"replay": (0.0486, 0.0669), "replay_without_speed_lag": (0.0962, 0.108),
          "simulate": (0.0964, 0.114), "simulate_delay": (0.0487, 0.0761),
          "eigenvalues": (0.0909, math.nan), "eigenvalues_delay": (0.0455, math.nan)}


def table(**changed: tuple[float, float]) -> list[OnsetRow]:
    onsets = {**ONSETS, **changed}
    return [OnsetRow(key, key, osc, div, "eigenvalues" if math.isnan(div) else "replay")
            for key, (osc, div) in onsets.items()]


def summary(rows: list[OnsetRow]) -> dict:
    return {
        "start_angles_deg": [60.1612, 29.8388],
        "controllers": {"feedback": {"rms_endpoint_error_m": 4.3e-3,
                                     "max_endpoint_error_m": 7.03e-3},
                        "feedforward": {"rms_endpoint_error_m": 4.2e-6,
                                        "max_endpoint_error_m": 7.0e-6}},
        "sampled_loop": {"thresholds": {
            "measured": {"simulated_threshold_K": 0.0910},
            "measured_one_sample_delay": {"simulated_threshold_K": 0.0456}}},
        "worked_solution": {
            "replay": {"feedback": {"max_endpoint_error_m": 7.19e-3},
                       "feedforward": {"max_endpoint_error_m": 1.97e-3}},
            "onset_table": {"rows": [
                {"key": r.key, "label": r.label, "method": r.method,
                 "oscillation_K": r.oscillation,
                 "divergence_K": None if math.isnan(r.divergence) else r.divergence}
                for r in rows]}},
    }


def test_the_account_reads_the_table():
    account = InstabilityAccount.from_rows(table(), simulated_threshold=0.091)
    assert (account.replay_oscillation, account.replay_divergence) == ONSETS["replay"]
    assert account.replay_without_lag == ONSETS["replay_without_speed_lag"][0]
    assert (account.threshold, account.delayed_threshold) == (0.0909, 0.0455)
    assert (account.reach_oscillation, account.reach_divergence) == ONSETS["simulate"]
    assert account.delayed_reach_oscillation == 0.0487
    assert account.simulated_threshold == 0.091
    assert math.isnan(account.delayed_simulated_threshold)
    assert account.observed == OBSERVED_K == 0.06
    assert account.observed_between_onsets and account.lag_is_a_delay
    assert InstabilityAccount.from_summary(summary(table())) == dataclasses.replace(
        account, simulated_threshold=0.0910, delayed_simulated_threshold=0.0456)
    assert onset_rows(summary(table())["worked_solution"]["onset_table"]["rows"])[4].key == \
        "eigenvalues"


def test_the_text_says_what_the_numbers_say():
    text = InstabilityAccount.from_rows(table(), simulated_threshold=0.0910).text()
    assert text.startswith(
        "The tutorial's K ~ 0.06 belongs to its worked solution's own scheme: replayed, that "
        "scheme's feedback loop starts to oscillate at K = 0.0486 and blows up from "
        "K = 0.0669, and 0.06 lies between the two. The accurate 100 Hz loop (zero-order "
        "hold, measured speed, no delay) is unstable above K = 0.0909 at the start pose "
        "(eigenvalues; 0.091 by simulation)")
    assert "oscillates from K = 0.0964 and blows up from K = 0.114, above the start pose's" \
        in text
    assert ("The worked solution's lagged speed update acts as a one-sample delay, which "
            "halves that threshold: K = 0.0455 at the start pose (eigenvalues), and the reach "
            "with a one-sample delay oscillates from K = 0.0487, where the replay does "
            "(0.0486); without the lag the replay oscillates from K = 0.0962.") in text


def test_other_numbers_give_other_words():
    """A replay onset above 0.06, and one far from the delayed loop's: said so."""
    late = InstabilityAccount.from_rows(table(replay=(0.07, 0.09)))
    assert not late.observed_between_onsets and not late.lag_is_a_delay
    text = late.text()
    assert text.startswith("The tutorial reported K ~ 0.06; its worked solution's own scheme, "
                           "replayed, starts to oscillate at K = 0.07 and blows up from "
                           "K = 0.09, and 0.06 lies outside them.")
    assert "does not act as a one-sample delay here" in text
    assert "belongs to" not in text and "where the replay does" not in text
    other = InstabilityAccount.from_rows(table(eigenvalues_delay=(0.03, math.nan))).text()
    assert "divides that threshold by 3" in other and "halves" not in other


def test_console_lines_lead_with_the_tutorials_k():
    lines = console_lines(summary(table()))
    assert lines == (
        "start angles: 60.16 deg, 29.84 deg",
        "feedback     RMS error 4.3000 mm, max 7.0300 mm",
        "feedforward  RMS error 0.0042 mm, max 0.0070 mm",
        "the tutorial's K ~ 0.06 lies between the onsets of its worked solution's scheme, "
        "replayed: it oscillates from K = 0.0486 and blows up from K = 0.0669 "
        "(onset_table.md)",
        "  its lagged speed update acts as a one-sample delay: with one, the 100 Hz loop is "
        "unstable above K = 0.0455 (eigenvalues), 0.0456 (simulation) and the reach "
        "oscillates from K = 0.0487; without the lag the replay oscillates from K = 0.0962",
        "the accurate 100 Hz loop is unstable above K = 0.0909 (eigenvalues), 0.0910 "
        "(simulation) at the start pose; the reach oscillates from K = 0.0964",
        "worked solution replayed, feedback: max error 7.1900 mm",
        "worked solution replayed, feedforward: max error 1.9700 mm",
    )


def test_missing_rows_and_summaries_are_refused():
    rows = [r for r in table() if r.key != "simulate_delay"]
    with pytest.raises(InvalidInputError, match=r"^the onset table lacks the rows "
                       r"\['simulate_delay'\] \(it has \['eigenvalues', "):
        InstabilityAccount.from_rows(rows)
    with pytest.raises(InvalidInputError,
                       match=r"^not a summary of pinfivebar tutorial: it lacks 'worked_solution'"):
        console_lines({"sampled_loop": {}})
