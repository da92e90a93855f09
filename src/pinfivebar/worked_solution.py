"""The tutorial's worked solution, replayed and explained (the public names).

:func:`replay` runs the worked solution's own numerical recursion on a robot's Pinocchio
model, with :class:`Quirks` switching each of its ingredients off;
:func:`instability_onset` finds the smallest gain K whose replayed reach is unstable,
and :func:`onset_table` / :func:`feedforward_errors` measure which ingredient gives the
tutorial its numbers. The code lives in :mod:`pinfivebar.simulation.replay` and
:mod:`pinfivebar.simulation.onset`.
"""

from .simulation.onset import (
    CRITERIA,
    CRITERION,
    FeedforwardErrors,
    Onset,
    OnsetRow,
    feedforward_errors,
    instability,
    instability_onset,
    onset_table,
    simulated_onset,
)
from .simulation.replay import FAITHFUL, QUIRK_NAMES, Quirks, replay

__all__ = [
    "CRITERIA",
    "CRITERION",
    "FAITHFUL",
    "FeedforwardErrors",
    "Onset",
    "OnsetRow",
    "QUIRK_NAMES",
    "Quirks",
    "feedforward_errors",
    "instability",
    "instability_onset",
    "onset_table",
    "replay",
    "simulated_onset",
]
