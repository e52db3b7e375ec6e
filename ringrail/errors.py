"""Exceptions raised by ringrail.

Every error the package raises on purpose is defined here and derives from
:class:`RingRailError`, so a caller can catch them all at once. Each also derives from
the built-in exception that ordinary code would expect (``ValueError``, ``TypeError``,
``OSError`` …), so ``except ValueError`` keeps working.
"""


class RingRailError(Exception):
    """Base class of all errors raised on purpose by ringrail."""


class InvalidParameterError(RingRailError, ValueError, TypeError):
    """An argument or hyper-parameter has a wrong type or value.

    The message names the parameter and quotes the value with ``!r``. Like
    scikit-learn's ``InvalidParameterError`` it is both a ``ValueError`` and a
    ``TypeError``, so callers catching either keep working.
    """


class NotFittedError(RingRailError, ValueError, AttributeError):
    """A learner was used (e.g. ``reproduce``) before ``fit``.

    Like scikit-learn's ``NotFittedError`` it is both a ``ValueError`` and an
    ``AttributeError``.
    """


class DemoFileError(RingRailError, ValueError):
    """A demonstration file is missing, corrupt, truncated or of an unknown schema version."""


class SceneError(RingRailError, ValueError):
    """A rail, ring or scene description cannot be built into a valid MuJoCo model."""


class OutputPathError(RingRailError, OSError):
    """An output path cannot be written (a directory, read-only, disk full).

    The message names the path. ``errno`` and ``filename`` are those of the underlying
    OS error when there was one (so callers can tell a full disk from a bad path).
    """

    def __str__(self) -> str:
        # OSError would print "[Errno N] None: path" once errno is set; keep the message.
        return str(self.args[0]) if len(self.args) == 1 else super().__str__()


class TerminationRequested(KeyboardInterrupt):
    """SIGTERM arrived; raised in the main thread so that the same clean-up runs as for Ctrl-C.

    The ``ringrail`` command turns it into exit status 143 (Ctrl-C: 130).
    """


class MixError(RingRailError, RuntimeError):
    """Neither the operator nor the fallback produced the demonstrations a demo mix needs."""


class WorkerStartError(RingRailError, RuntimeError):
    """Worker processes could not start (typically a script without a ``__main__`` guard)."""


class GridFileError(RingRailError, ValueError):
    """A grid file (``--grid``) cannot be read or does not describe a valid grid; names the file."""


class OperatorStateError(RingRailError, RuntimeError):
    """A scripted teleoperator was asked to act before ``reset`` or past its step budget."""


class LearnerPluginError(RingRailError, ValueError):
    """A learner plugin (entry point ``ringrail.learners``) cannot be loaded or is not callable."""


class ResultsFileError(RingRailError, ValueError):
    """A file read as a ringrail ``results.json`` is not one (wrong or missing schema)."""


class DTWBackendError(RingRailError, ImportError):
    """dtaidistance's compiled C library is not importable (the pure-Python path is ~100x
    slower)."""
