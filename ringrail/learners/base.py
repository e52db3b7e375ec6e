"""The learner contract, the registry of learners and plugin discovery.

A learner follows scikit-learn's conventions: hyper-parameters are constructor
arguments stored unchanged (and validated in ``fit``), fitted attributes end in ``_``,
``fit`` returns ``self``. :class:`BaseLearner` implements the data handling shared by
all methods:

``fit(X, labels)``
    validate -> align (DTW or linear, :mod:`ringrail.learners.preprocess`) -> standardise
    -> ``_fit_aligned`` (the method itself) on an (N, T, Q) array.
``reproduce(n_steps)``
    (n_steps, Q) trajectory on normalised time [0, 1], in the data's units.
``fit_demos(demo_set)`` / ``reproduce_poses(n_steps)``
    the same on (T, 7) poses, orientations in the tangent space of the mean rotation.

Standardisation is *isotropic*: every dimension is centred, and all are divided by one
scale, the root-mean-square of the per-dimension standard deviations. One scale keeps
Euclidean geometry (distances to failures, d_max) undistorted while making every
hyper-parameter independent of the units (metres for the ring task, unit amplitudes in
the 2-D study).

Registry: ``@register_learner("name")`` adds a class or factory (and returns it
unchanged); ``make_learner(name, random_state=..., **hyper)`` builds one;
``available_learners()`` lists built-in names plus plugins published by other installed
packages under the entry-point group ``ringrail.learners``, e.g. in their pyproject::

    [project.entry-points."ringrail.learners"]
    mymethod = "mypkg.learner:MyLearner"
"""

from __future__ import annotations

import numbers
import warnings
from importlib.metadata import entry_points
from typing import Any, ClassVar

import numpy as np
from sklearn.base import BaseEstimator
from threadpoolctl import threadpool_limits

from ringrail._validation import (
    Interval,
    StrOptions,
    check_random_state,
    check_scalar,
    validate_params,
)
from ringrail.errors import InvalidParameterError, LearnerPluginError, NotFittedError
from ringrail.learners import preprocess

__all__ = [
    "BaseLearner",
    "register_learner",
    "make_learner",
    "available_learners",
    "get_learner_factory",
    "ENTRY_POINT_GROUP",
]

ENTRY_POINT_GROUP = "ringrail.learners"

_REGISTRY: dict[str, object] = {}


def register_learner(name: str):
    """Decorator registering a learner class or factory under ``name``.

    The factory is called as ``factory(random_state=..., **hyper)``. The decorator
    returns the decorated object unchanged.

    Raises:
        InvalidParameterError: ``name`` is not a non-empty string or is already registered.
    """
    if not isinstance(name, str) or not name:
        raise InvalidParameterError(f"learner name must be a non-empty string, got {name!r}")

    def decorator(factory):
        if name in _REGISTRY:
            raise InvalidParameterError(
                f"a learner named {name!r} is already registered ({_REGISTRY[name]!r})"
            )
        if not callable(factory):
            raise InvalidParameterError(
                f"learner {name!r} must be a class or callable, got {factory!r}"
            )
        _REGISTRY[name] = factory
        return factory

    return decorator


def _plugin_entry_points() -> dict:
    try:
        eps = entry_points(group=ENTRY_POINT_GROUP)
    except Exception as exc:  # a broken installed distribution must not break ringrail
        warnings.warn(
            f"could not read entry points {ENTRY_POINT_GROUP!r}: {exc}",
            RuntimeWarning,
            stacklevel=3,
        )
        return {}
    return {ep.name: ep for ep in eps}


def available_learners() -> list[str]:
    """Sorted names of built-in and plugin learners."""
    _ensure_builtins()
    return sorted(set(_REGISTRY) | set(_plugin_entry_points()))


def get_learner_factory(name: str):
    """The class or factory registered (or published as a plugin) under ``name``.

    Raises:
        InvalidParameterError: unknown name (the message lists the available ones).
        LearnerPluginError: the plugin of that name fails to import or is not callable.
    """
    _ensure_builtins()
    if not isinstance(name, str):
        raise InvalidParameterError(
            f"learner name must be a string, got {name!r}; available: {available_learners()!r}"
        )
    if name in _REGISTRY:
        return _REGISTRY[name]
    eps = _plugin_entry_points()
    if name in eps:
        try:
            factory = eps[name].load()
        except Exception as exc:
            raise LearnerPluginError(
                f"learner plugin {name!r} ({eps[name].value!r}) failed to load: {exc}"
            ) from exc
        if not callable(factory):
            raise LearnerPluginError(
                f"learner plugin {name!r} ({eps[name].value!r}) is not callable: {factory!r}"
            )
        return factory
    raise InvalidParameterError(f"unknown learner {name!r}; available: {available_learners()!r}")


def make_learner(name: str, random_state=None, **hyper):
    """Build the learner called ``name``.

    Args:
        name: e.g. "gmm", "tlfsd", "proposed" (see :func:`available_learners`).
        random_state: None, int or numpy Generator, passed to the learner.
        **hyper: hyper-parameters of the learner's constructor.

    Returns:
        An unfitted learner.
    """
    return get_learner_factory(name)(random_state=random_state, **hyper)


def _ensure_builtins():
    # The built-in modules register themselves on import; importing them here (not at
    # the top) avoids a circular import, since they import this module.
    from ringrail.learners import gmm, proposed, tlfsd  # noqa: F401


class BaseLearner(BaseEstimator):
    """Base class: input handling, standardisation and pose conversion.

    Subclasses define ``__init__`` (storing hyper-parameters only, including
    ``align`` ("auto", "dtw" or "linear"), ``dtw_band`` (fraction of the longer demo,
    or None for exact DTW), ``n_samples`` and ``random_state``), ``_validate_params``,
    ``_fit_aligned(Z, aligned, rng)`` on standardised data Z (N, T, Q) with the
    :class:`~ringrail.learners.preprocess.AlignedDemos` in data units (labels, grid,
    raw failure samples), and either
    ``_predict_standardised(t)`` or set ``trajectory_`` (T, Q) standardised.

    Fitted attributes: ``n_features_in_`` (Q), ``n_demos_``, ``t_`` (T,) normalised
    time grid, ``aligned_`` (N, T, Q) aligned demos (data units), ``aligned_labels_``
    (N, T), ``failed_`` (N,) bool, ``reference_index_``, ``center_`` (Q,), ``scale_``.
    After :meth:`fit_demos` also ``duration_`` (s), ``mean_rotation_`` (4,),
    ``rotation_length_``.
    """

    # Constraints per hyper-parameter, scikit-learn style; subclasses extend the dict.
    # n_samples and dtw_band keep their own checks: their messages say what they mean.
    _parameter_constraints: ClassVar[dict[str, list[Any]]] = {
        "align": [StrOptions(preprocess.ALIGN_METHODS)],
        "random_state": ["random_state"],
    }

    def _validate_params(self):
        validate_params(
            self.get_params(deep=False), self._parameter_constraints, caller=type(self).__name__
        )
        if self.n_samples is not None and not Interval(
            numbers.Integral, 2, preprocess.MAX_SAMPLES
        ).is_satisfied_by(self.n_samples):
            raise InvalidParameterError(
                f"n_samples must be None or an integer in [2, {preprocess.MAX_SAMPLES}] (the "
                "common time grid; "
                f"reproduce(n_steps) interpolates onto any length), got {self.n_samples!r}"
            )
        band = getattr(self, "dtw_band", preprocess.DTW_BAND)
        if band is not None and not Interval(numbers.Real, 0, 1, closed="right").is_satisfied_by(
            band
        ):
            raise InvalidParameterError(
                f"dtw_band must be None (exact DTW) or a number in (0, 1], got {band!r}"
            )

    def gmm_settings(self):
        """The learner's GMM hyper-parameters as one :class:`~ringrail.learners.gmm.GMMSettings`."""
        from ringrail.learners.gmm import GMMSettings

        return GMMSettings(
            self.max_components,
            self.reg_covar,
            self.bic_samples,
            self.n_components,
            getattr(self, "selection", "bic"),
        )

    # ----------------------------------------------------------------- fitting
    def fit(self, X, labels=None):
        """Fit on demonstrations.

        Args:
            X: sequence of N arrays of shape (T_i, Q) (lengths may differ).
            labels: None (all successful) or N bool arrays of shape (T_i,), True where
                the step failed (e.g. ring-wire contact).

        Returns:
            self.
        """
        # Every matrix here is tiny (Q + 1 <= ~10): multi-threaded BLAS only adds
        # synchronisation, and on a shared 2-core machine it made EM ~15x slower.
        with threadpool_limits(limits=1, user_api="blas"):
            return self._fit(X, labels)

    def _fit(self, X, labels):
        self._validate_params()
        demos, labs = preprocess.validate_demos(X, labels)
        for attr in ("duration_", "mean_rotation_", "rotation_length_"):
            self.__dict__.pop(attr, None)  # pose attributes belong to fit_demos only
        rng = check_random_state(self.random_state)
        self.is_fitted_ = False  # a fit that fails half-way must not look fitted
        aligned = preprocess.align_demos(
            demos,
            labs,
            method=self.align,
            n_samples=self.n_samples,
            dtw_band=getattr(self, "dtw_band", preprocess.DTW_BAND),
        )
        Y = aligned.Y
        N, T, Q = Y.shape
        flat = Y.reshape(N * T, Q)
        center = flat.mean(axis=0)
        scale = float(np.sqrt(np.mean(flat.var(axis=0))))
        if not np.isfinite(scale) or scale <= 1e-12 * max(1.0, float(np.abs(center).max())):
            scale = 1.0  # constant data: nothing to normalise
        self.center_ = center
        self.scale_ = scale
        self.n_features_in_ = Q
        self.n_demos_ = N
        self.t_ = aligned.t
        self.aligned_ = Y
        self.aligned_labels_ = aligned.labels
        self.failed_ = aligned.failed
        self.reference_index_ = aligned.reference
        self._fit_aligned((Y - center) / scale, aligned, rng)
        self.is_fitted_ = True
        return self

    def _fit_aligned(self, Z, aligned, rng):  # pragma: no cover - abstract
        raise NotImplementedError

    # ----------------------------------------------------------------- output
    def _check_fitted(self):
        if not getattr(self, "is_fitted_", False):
            raise NotFittedError(
                f"this {type(self).__name__} is not fitted yet; call fit(X, labels) or "
                "fit_demos(demo_set) first"
            )

    def _unscale(self, Z):
        return Z * self.scale_ + self.center_

    def _predict_standardised(self, t):
        # Optimisation-based learners store their solution on the fit grid; linear
        # interpolation onto another grid keeps it exactly on the grid points.
        traj = self.trajectory_
        return np.stack([np.interp(t, self.t_, traj[:, q]) for q in range(traj.shape[1])], axis=1)

    def reproduce(self, n_steps: int) -> np.ndarray:
        """Reproduction on ``n_steps`` points of normalised time [0, 1].

        Args:
            n_steps: integer >= 2.

        Returns:
            shape (n_steps, Q), data units.

        Raises:
            NotFittedError: before ``fit``.
            InvalidParameterError: bad ``n_steps``.
        """
        self._check_fitted()
        n_steps = check_scalar(n_steps, "n_steps", numbers.Integral, min_val=2)
        return self._unscale(self._predict_standardised(np.linspace(0.0, 1.0, n_steps)))

    # ----------------------------------------------------------------- poses
    def fit_demos(self, demo_set, rotation_length: float = 0.01):
        """Fit on demonstrations carrying ``.t`` (T,), ``.pose`` (T, 7), ``.contact`` (T,).

        Orientations are learned as ``rotation_length * log(q_mean^-1 q)`` (metres; see
        :func:`preprocess.poses_to_features`), so Q = 6 features in metres.

        Args:
            demo_set: iterable of demonstration objects (e.g. ``ringrail.demos.DemoSet``).
            rotation_length: metres per radian for the rotation part (default 0.01 m,
                about a ring radius).

        Returns:
            self.
        """
        try:
            demos = list(demo_set)
        except TypeError:
            raise InvalidParameterError(
                f"demo_set must be an iterable of demonstrations, got {demo_set!r}"
            ) from None
        if not demos:
            raise InvalidParameterError(
                f"demo_set must contain at least one demonstration, got {demo_set!r}"
            )
        poses, labels, durations, times = [], [], [], []
        for i, d in enumerate(demos):
            for attr in ("t", "pose", "contact"):
                if not hasattr(d, attr):
                    raise InvalidParameterError(f"demo_set[{i}] has no attribute {attr!r}: {d!r}")
            t = np.asarray(d.t, dtype=float)
            if t.ndim != 1 or len(t) < 2 or not np.all(np.isfinite(t)):
                raise InvalidParameterError(
                    f"demo_set[{i}].t must be a finite (T,) array with T >= 2, got shape "
                    f"{t.shape!r}"
                )
            if np.any(np.diff(t) <= 0):
                raise InvalidParameterError(
                    f"demo_set[{i}].t must be strictly increasing, got {t[:5]!r}..."
                )
            pose, contact = np.asarray(d.pose, dtype=float), np.asarray(d.contact)
            if pose.ndim != 2 or len(pose) != len(t):
                raise InvalidParameterError(
                    f"demo_set[{i}].pose must have one row per time stamp ({len(t)}), got shape "
                    f"{pose.shape!r}"
                )
            if contact.shape != t.shape:
                raise InvalidParameterError(
                    f"demo_set[{i}].contact must have shape {t.shape!r} like .t, got shape "
                    f"{contact.shape!r}"
                )
            poses.append(pose)
            labels.append(contact)
            durations.append(float(t[-1] - t[0]))
            times.append(t)
        feats, q_ref = preprocess.poses_to_features(poses, rotation_length)
        # The learners index samples, not seconds: a demo recorded at an uneven rate is
        # first resampled to uniform time (same number of samples).
        for i, (f, t) in enumerate(zip(feats, times)):
            if len(t) > 2 and np.ptp(np.diff(t)) > 1e-6 * (t[-1] - t[0]) / (len(t) - 1):
                feats[i], labels[i] = preprocess.uniform_in_time(f, np.asarray(labels[i]), t)
        self.fit(feats, labels)
        self.duration_ = float(np.mean(durations))
        self.mean_rotation_ = q_ref
        self.rotation_length_ = float(rotation_length)
        return self

    def reproduce_poses(self, n_steps: int) -> np.ndarray:
        """Reproduction as poses after :meth:`fit_demos`.

        Args:
            n_steps: integer >= 2.

        Returns:
            shape (n_steps, 7): x y z qw qx qy qz with unit quaternions.
        """
        self._check_fitted()
        if not hasattr(self, "mean_rotation_"):
            raise NotFittedError(
                f"reproduce_poses needs fit_demos(demo_set); this {type(self).__name__} was fitted "
                "with fit(X, labels)"
            )
        return preprocess.features_to_poses(
            self.reproduce(n_steps), self.mean_rotation_, self.rotation_length_
        )
