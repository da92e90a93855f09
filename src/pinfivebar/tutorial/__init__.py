"""The course tutorial: its reach, the app that reproduces it, the worked solution replayed.

Everything specific to the tutorial, in one place:

- :mod:`.reach`: the tutorial's reach, gains and sampling period
  (:func:`tutorial_reference`, ``TUTORIAL_K``, ``TUTORIAL_k``, ``SAMPLED_PERIOD``, ...);
- :mod:`.app`: :func:`run_tutorial`, Question 2 reproduced end to end (the reach under
  both controllers, the gain sweep, the sampled loop's threshold, figures, summary and
  scene), with :mod:`.replay_outputs` for the worked solution's part of its outputs;
- :mod:`.worked_solution`: :func:`replay`, the worked solution's own numerical scheme on
  the Pinocchio model, with :class:`Quirks` switching each of its ingredients off;
- :mod:`.onset`: where the replayed reach turns unstable (:func:`instability_onset`,
  :func:`onset_table`) and the feedforward errors against K (:func:`feedforward_errors`);
- :mod:`.account`: the one account of the tutorial's instability that the console, the
  summary, the gain-sweep figure and the docs give (:class:`InstabilityAccount`), from
  the onset table's numbers;
- :mod:`.replay_plots`: figures of the replay beside the accurate runs;
- :mod:`.analytic` and :mod:`.symbolic`: the tutorial's handwritten alpha/beta/gamma
  model (:class:`TutorialModel`) and its sympy derivation, independent references that
  the tests compare the package with. They are written apart from Pinocchio on purpose
  and import nothing of the package but the model layer and its private helpers (sympy
  is imported by :mod:`.symbolic` only, which is not imported here).

The layer sits above ``viz`` and below ``apps``: it may use every layer below it, and
only the command line imports it.
"""

from .account import InstabilityAccount
from .analytic import TutorialModel
from .app import TutorialResult, run_tutorial
from .onset import feedforward_errors, instability_onset, onset_table
from .reach import tutorial_reference
from .worked_solution import FAITHFUL, Quirks, replay

__all__ = [
    "FAITHFUL",
    "InstabilityAccount",
    "Quirks",
    "TutorialModel",
    "TutorialResult",
    "feedforward_errors",
    "instability_onset",
    "onset_table",
    "replay",
    "run_tutorial",
    "tutorial_reference",
]
