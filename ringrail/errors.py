"""Exceptions raised by ringrail.

Every error the package raises on purpose derives from :class:`RingRailError`, so a
caller can catch them all at once; the ones caused by bad input also derive from
``ValueError`` so that ordinary ``except ValueError`` code keeps working.
"""


class RingRailError(Exception):
    """Base class of all errors raised on purpose by ringrail."""


class NotFittedError(RingRailError, ValueError, AttributeError):
    """A learner was used (e.g. ``reproduce``) before ``fit``.

    Like scikit-learn's ``NotFittedError`` it is both a ``ValueError`` and an
    ``AttributeError``.
    """


class DemoFileError(RingRailError, ValueError):
    """A demonstration file is missing, corrupt, truncated or of an unknown schema version."""


class SceneError(RingRailError, ValueError):
    """A rail, ring or scene description cannot be built into a valid MuJoCo model."""
