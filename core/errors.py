"""Exception types raised by tactile-glances.

Every error a user can cause derives from :class:`TactileGlancesError`, so the
command line can turn it into a one-line message instead of a traceback.
"""

from __future__ import annotations


class TactileGlancesError(Exception):
    """Base class for all errors caused by bad input or configuration."""


class GridError(TactileGlancesError, ValueError):
    """A grid is malformed, or two arrays do not live on the same grid."""


class HypothesisError(TactileGlancesError, ValueError):
    """Hypotheses have the wrong shape, dtype, range, or contain NaN."""


class WeightError(TactileGlancesError, ValueError):
    """Weights have the wrong shape, range, or are all zero."""


class GroundTruthError(TactileGlancesError, ValueError):
    """A ground-truth voxel array is empty or malformed."""


class MeshError(TactileGlancesError, ValueError):
    """A mesh file is unreadable, empty, degenerate or not watertight."""


class ConfigError(TactileGlancesError, ValueError):
    """An option value is unknown or out of range."""


class ResultsError(TactileGlancesError):
    """A results folder exists with a different config, or is malformed."""


class ProbeError(TactileGlancesError):
    """A probe was configured wrongly (not a touch outcome: those are never errors)."""


class ExplorationError(TactileGlancesError):
    """A run cannot go on for a reason found while it runs (not a bad option)."""


class NoCandidateError(ExplorationError):
    """No target voxel is left to choose (every candidate excluded or observed)."""


class WriteError(TactileGlancesError, OSError):
    """A file could not be written (a full disk, a read-only place, no permission); it is
    an OSError too, and what was at the path before is left as it was."""


class Terminated(KeyboardInterrupt):
    """The process was sent SIGTERM (a cluster's scheduler ending a job, ``kill``): handled
    as Ctrl-C is, so a run keeps the touches it finished, with its own exit code (143)."""
