"""One account of the tutorial's instability, written from the numbers that support it.

The tutorial saw its feedback loop go unstable "around K ~ 0.06". Three loops have a
threshold near there, and only one of them is the tutorial's:

- the worked solution's own scheme, replayed (:func:`~pinfivebar.tutorial.replay`): it
  starts to oscillate at one gain and blows up at a higher one, and the tutorial's 0.06
  lies between -- this is the loop the tutorial ran;
- the accurate 100 Hz loop (:func:`~pinfivebar.simulate` with ``control_period=0.01``,
  zero-order hold, measured speed, no delay), unstable above ``2 lambda_min / (k T)`` at
  the start pose, about 0.091;
- the same loop with a one-sample delay, whose threshold is about half as high: the
  worked solution's lagged speed update acts as that delay, so its onset lies between the
  delayed loop's eigenvalue threshold and the delayed reach's onset.

:class:`InstabilityAccount` holds those numbers, taken from the onset table
(:func:`~pinfivebar.tutorial.onset.onset_table`) and, when known, from the thresholds
found by simulation at the start pose; :meth:`InstabilityAccount.text` writes the account
in words and :func:`console_lines` the lines ``pinfivebar tutorial`` prints. The console,
``summary.json``, the gain-sweep figure, the notebook and the documentation all take
their numbers from here, so they tell the same story.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass

from ..exceptions import InvalidInputError
from .onset import OnsetRow

__all__ = ["OBSERVED_K", "InstabilityAccount", "console_lines", "onset_rows"]

#: The gain [N m/rad] around which the worked solution saw its feedback loop go unstable
#: (its words: "unstable around K ~ 0.06").
OBSERVED_K = 0.06
#: Keys of the onset-table rows the account reads.
_NEEDED = ("replay", "replay_without_speed_lag", "simulate", "simulate_delay", "eigenvalues",
           "eigenvalues_delay")


def onset_rows(rows: Iterable[Mapping]) -> tuple[OnsetRow, ...]:
    """The onset table's rows as ``summary.json`` stores them, back as :class:`OnsetRow`.

    Args:
        rows: Dicts with ``key``, ``label``, ``oscillation_K``, ``divergence_K`` (None for
            the eigenvalue rows) and ``method``.
    """
    return tuple(OnsetRow(r["key"], r["label"], float(r["oscillation_K"]),
                          math.nan if r["divergence_K"] is None else float(r["divergence_K"]),
                          r["method"]) for r in rows)


@dataclass(frozen=True)
class InstabilityAccount:
    """The gains of the tutorial's instability, and the account they give.

    Attributes:
        replay_oscillation: The replayed scheme's feedback loop starts to oscillate here
            [N m/rad].
        replay_divergence: The replayed scheme's feedback loop blows up from here [N m/rad].
        replay_without_lag: The replay's oscillation onset without its lagged speed update
            [N m/rad].
        threshold: The accurate 100 Hz loop's threshold at the start pose, from the
            eigenvalues [N m/rad].
        reach_oscillation: The reach under the accurate 100 Hz loop oscillates from here
            [N m/rad].
        reach_divergence: The reach under the accurate 100 Hz loop blows up from here
            [N m/rad].
        delayed_threshold: The threshold at the start pose with a one-sample delay, from
            the eigenvalues [N m/rad].
        delayed_reach_oscillation: The reach with a one-sample delay oscillates from here
            [N m/rad].
        simulated_threshold: The accurate 100 Hz loop's threshold at the start pose found
            by simulation [N m/rad] (NaN: not known).
        delayed_simulated_threshold: The same with a one-sample delay [N m/rad] (NaN: not
            known).
        observed: The gain the tutorial reports [N m/rad], :data:`OBSERVED_K`.
    """

    replay_oscillation: float
    replay_divergence: float
    replay_without_lag: float
    threshold: float
    reach_oscillation: float
    reach_divergence: float
    delayed_threshold: float
    delayed_reach_oscillation: float
    simulated_threshold: float = math.nan
    delayed_simulated_threshold: float = math.nan
    observed: float = OBSERVED_K

    @classmethod
    def from_rows(cls, rows: Iterable[OnsetRow], *, simulated_threshold: float = math.nan,
                  delayed_simulated_threshold: float = math.nan) -> InstabilityAccount:
        """The account of an onset table (:func:`~pinfivebar.tutorial.onset.onset_table`).

        Args:
            rows: The table's rows.
            simulated_threshold: The 100 Hz loop's threshold at the start pose found by
                simulation [N m/rad], if known.
            delayed_simulated_threshold: The same with a one-sample delay [N m/rad], if
                known.

        Raises:
            InvalidInputError: If a row the account needs is missing.
        """
        by_key = {r.key: r for r in rows}
        missing = [key for key in _NEEDED if key not in by_key]
        if missing:
            raise InvalidInputError(
                f"the onset table lacks the rows {missing} (it has {sorted(by_key)})")
        return cls(
            replay_oscillation=by_key["replay"].oscillation,
            replay_divergence=by_key["replay"].divergence,
            replay_without_lag=by_key["replay_without_speed_lag"].oscillation,
            threshold=by_key["eigenvalues"].oscillation,
            reach_oscillation=by_key["simulate"].oscillation,
            reach_divergence=by_key["simulate"].divergence,
            delayed_threshold=by_key["eigenvalues_delay"].oscillation,
            delayed_reach_oscillation=by_key["simulate_delay"].oscillation,
            simulated_threshold=float(simulated_threshold),
            delayed_simulated_threshold=float(delayed_simulated_threshold))

    @classmethod
    def from_summary(cls, summary: Mapping) -> InstabilityAccount:
        """The account of a ``summary.json`` of ``pinfivebar tutorial`` (as a dict).

        Raises:
            InvalidInputError: If the summary lacks the onset table or the thresholds.
        """
        try:
            rows = onset_rows(summary["worked_solution"]["onset_table"]["rows"])
            thresholds = summary["sampled_loop"]["thresholds"]
            simulated = thresholds["measured"]["simulated_threshold_K"]
            delayed = thresholds["measured_one_sample_delay"]["simulated_threshold_K"]
        except (KeyError, TypeError) as exc:
            raise InvalidInputError(
                f"not a summary of pinfivebar tutorial: it lacks {exc}") from exc
        return cls.from_rows(rows, simulated_threshold=math.nan if simulated is None
                             else simulated, delayed_simulated_threshold=math.nan
                             if delayed is None else delayed)

    @property
    def observed_between_onsets(self) -> bool:
        """Whether the tutorial's K lies between the replay's oscillation and blow-up."""
        return self.replay_oscillation <= self.observed <= self.replay_divergence

    @property
    def lag_is_a_delay(self) -> bool:
        """Whether the replay's onset lies where the one-sample-delay loop's do (5 %)."""
        low, high = sorted((self.delayed_threshold, self.delayed_reach_oscillation))
        return 0.95 * low <= self.replay_oscillation <= 1.05 * high

    def as_dict(self) -> dict:
        """The numbers, JSON-ready (None where unknown), with the account in words."""
        numbers = {name: None if math.isnan(value) else value
                   for name, value in asdict(self).items()}
        return {**numbers, "observed_between_onsets": self.observed_between_onsets,
                "lag_is_a_delay": self.lag_is_a_delay, "text": self.text()}

    def text(self) -> str:
        """The account in words: one paragraph, every number from the account's fields."""
        onsets = (f"starts to oscillate at K = {self.replay_oscillation:.3g} and blows up "
                  f"from K = {self.replay_divergence:.3g}")
        if self.observed_between_onsets:
            first = (f"The tutorial's K ~ {self.observed:g} belongs to its worked solution's "
                     f"own scheme: replayed, that scheme's feedback loop {onsets}, and "
                     f"{self.observed:g} lies between the two.")
        else:
            first = (f"The tutorial reported K ~ {self.observed:g}; its worked solution's own "
                     f"scheme, replayed, {onsets}, and {self.observed:g} lies outside them.")
        simulated = ("" if math.isnan(self.simulated_threshold)
                     else f"; {self.simulated_threshold:.3g} by simulation")
        later = (", above the start pose's threshold since the arm moves to poses of larger "
                 "lambda_min" if self.reach_oscillation > self.threshold else "")
        accurate = ("The accurate 100 Hz loop (zero-order hold, measured speed, no delay) is "
                    f"unstable above K = {self.threshold:.3g} at the start pose (eigenvalues"
                    f"{simulated}); the reach under it oscillates from "
                    f"K = {self.reach_oscillation:.3g} and blows up from "
                    f"K = {self.reach_divergence:.3g}{later}.")
        delayed_simulated = ("" if math.isnan(self.delayed_simulated_threshold)
                             else f"; {self.delayed_simulated_threshold:.3g} by simulation")
        ratio = self.delayed_threshold / self.threshold
        halves = ("halves that threshold" if 0.45 <= ratio <= 0.55
                  else f"divides that threshold by {1.0 / ratio:.2g}")
        delay = (f"K = {self.delayed_threshold:.3g} at the start pose (eigenvalues"
                 f"{delayed_simulated}), and the reach with a one-sample delay oscillates "
                 f"from K = {self.delayed_reach_oscillation:.3g}")
        if self.lag_is_a_delay:
            lag = ("The worked solution's lagged speed update acts as a one-sample delay, "
                   f"which {halves}: {delay}, where the replay does "
                   f"({self.replay_oscillation:.3g})")
        else:
            lag = ("The worked solution's lagged speed update does not act as a one-sample "
                   f"delay here: such a delay {halves}, {delay}, the replay from "
                   f"K = {self.replay_oscillation:.3g}")
        return (f"{first} {accurate} {lag}; without the lag the replay oscillates from "
                f"K = {self.replay_without_lag:.3g}.")


def console_lines(summary: Mapping) -> tuple[str, ...]:
    """What ``pinfivebar tutorial`` prints, from its ``summary.json`` (as a dict).

    The start angles, both controllers' errors, the account of the instability (the
    replayed scheme first, then the one-sample delay it acts as, then the accurate 100 Hz
    loop), and the replay's errors at the tutorial's gains.

    Raises:
        InvalidInputError: If the summary lacks what the lines need.
    """
    account = InstabilityAccount.from_summary(summary)
    try:
        angles = summary["start_angles_deg"]
        controllers = summary["controllers"]
        replayed = summary["worked_solution"]["replay"]
    except KeyError as exc:
        raise InvalidInputError(f"not a summary of pinfivebar tutorial: it lacks {exc}") from exc
    lines = [f"start angles: {angles[0]:.2f} deg, {angles[1]:.2f} deg"]
    lines += [f"{name:12s} RMS error {c['rms_endpoint_error_m'] * 1e3:.4f} mm, "
              f"max {c['max_endpoint_error_m'] * 1e3:.4f} mm" for name, c in controllers.items()]
    simulated = ("" if math.isnan(account.simulated_threshold)
                 else f", {account.simulated_threshold:.4f} (simulation)")
    delayed = ("" if math.isnan(account.delayed_simulated_threshold)
               else f", {account.delayed_simulated_threshold:.4f} (simulation)")
    where = "between" if account.observed_between_onsets else "outside"
    lines += [
        f"the tutorial's K ~ {account.observed:g} lies {where} the onsets of its worked "
        f"solution's scheme, replayed: it oscillates from K = {account.replay_oscillation:.4f}"
        f" and blows up from K = {account.replay_divergence:.4f} (onset_table.md)",
        f"  its lagged speed update {'acts' if account.lag_is_a_delay else 'does not act'} "
        f"as a one-sample delay: with one, the 100 Hz loop is unstable above "
        f"K = {account.delayed_threshold:.4f} (eigenvalues){delayed} and the reach "
        f"oscillates from K = {account.delayed_reach_oscillation:.4f}; without the lag the "
        f"replay oscillates from K = {account.replay_without_lag:.4f}",
        f"the accurate 100 Hz loop is unstable above K = {account.threshold:.4f} "
        f"(eigenvalues){simulated} at the start pose; the reach oscillates from "
        f"K = {account.reach_oscillation:.4f}",
    ]
    lines += [f"worked solution replayed, {name}: max error "
              f"{c['max_endpoint_error_m'] * 1e3:.4f} mm" for name, c in replayed.items()]
    return tuple(lines)
