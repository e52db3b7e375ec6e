"""The study's method: GMM on successes + DMM on failures + multi-objective optimisation.

From aligned, standardised demos (see :mod:`ringrail.learners.base`):

* m_s(t): GMR mean of a GMM fitted to the successful demos. With no successful demo,
  the GMM is fitted to the failed demos' *non-failed* steps instead, plus all samples
  of the time steps at which every demo failed (so the prior has no gap to
  extrapolate across); with fewer than 2 (Q + 1) non-failed samples in all, m_s is
  dropped and the DMM mode alone is imitated.
* m_f(t): the donut mixture's time-indexed mode over the failed demos
  (:class:`ringrail.learners.dmm.DonutMixtureModel`, exploration ``epsilon``).
* failure points F: every failure-labelled raw sample x_f of the failed demos, at the
  normalised time t_f it was aligned to.
* registration (``register_failed``): when the demos were only resampled linearly
  (Q = 1), each failed demo is first warped in time onto m_s by a smooth monotone warp
  fitted on its non-failed steps (:func:`ringrail.learners.preprocess.register_warp`),
  so that its failures (t_f) and the DMM see it on the successes' clock. Under DTW
  alignment the demos already share the reference's clock and nothing is done.

The reproduction X (T, Q) minimises, with h = 1 / (T - 1)::

    J = (1/T) [ a1 sum_t |X_t - m_s(t)|^2 + a2 sum_t |X_t - m_f(t)|^2          (J_imit, eq. 11)
              + a3 sum_t (1/k) sum_{f in F(t)} phi(|X_t - x_f|)                  (J_avoid, eq. 12)
              + a4 h^-4 sum_t |X_{t+1} - 2 X_t + X_{t-1}|^2                      (J_smooth, eq. 13)
              + a5 h^-2 sum_t mean_n |(X_{t+1} - X_t) - (x^n_{t+1} - x^n_t)|^2 ]  (J_grad, eq. 14)

F(t) = the failure points within ``time_window`` of t (found once with a scipy cKDTree
on the failure times), thinned evenly in time to at most k = ``n_near``.

``avoid="side"`` (default): phi_f = max(0, n_f . (X_t - p_f(t)) + margin)^2, a one-sided
half-space on the side the failure deviated to, ``margin`` behind the failure's own
position (danger directions n_f, the transported points p_f and the data-driven margin:
:mod:`ringrail.learners.failures`). The DMM mode's weight a2 (default 0, see the class
doc) is applied per step, times the failed demos' local share of non-failed samples:
where they failed, their mode is not evidence of a good state.

``avoid="hinge"`` (the previous default): phi = max(0, d_max - d)^2 over the same pairs.
Two refinements make "near" mean "near in the sense of the task" (both also used by
"side" through p_f):

* *transport*: a failure observed at t_f with offset o_f = x_f - m(t_f) from the prior
  m (= m_s, or m_f without a prior) is compared with X_t as the point m(t) + o_f, i.e.
  the hinge asks "does X deviate from the prior the way that failure did?". Compared
  raw, on a fast-moving stretch a failure a few steps earlier sits where the good path
  is a few steps later, and the hinge would push the good path off its course;
* *lag*: d^2 = |X_t - (m(t) + o_f)|^2 + (d_max (t - t_f) / time_window)^2, so the push of
  a failure fades out towards the window's edge.

``avoid="paper"``: phi(d) = (d - d_max)^2 with d = |X_t - x_f| over *every* failure
point, as printed in the study (it also pulls X towards failures that are farther than
d_max, so it distorts the whole trajectory; kept for comparison). Differences from the
printed sums, all constant rescalings of the weights: the 1/T and h-powers make the
weights independent of the grid size T
(J_smooth and J_grad then approximate integrals of |X''|^2 and |X' - x'|^2 over
normalised time), the hinge sum is divided by the constant k, and in "paper" mode
and in J_grad the sums over failure points and demos are means. J_grad is computed as
|(X_{t+1} - X_t) - mean_n (x^n_{t+1} - x^n_t)|^2, which equals the mean over demos up to
a constant (their spread about the mean; ``costs_["grad"]`` leaves it out). J_grad's
reference velocity (the demos' mean) is low-passed by a Gaussian of std ``grad_smoothing``
(normalised time): unfiltered, it copies the operators' tremor into the reproduction.

Scale: everything is computed in the learner's isotropically standardised units (data
divided by its overall spread), so the weights mean the same for a 2-D study with unit
amplitudes and for ring poses in metres. For "hinge"/"paper", ``d_max=None`` sets d_max
to half the median distance between the failure points and the prior (m_s, or m_f
without one) at their time -- a margin that grows with the failures' size, which is why
"side" replaced it. ``margin`` and ``d_max`` given as numbers are in the data's units.

The optimisation is scipy's L-BFGS-B with analytic gradients, started from the exact
minimiser of the quadratic terms and preconditioned by their banded Cholesky factor
(:class:`ringrail.learners.objective.BandedQuadratic`).
"""

from __future__ import annotations

import numbers
import time
from dataclasses import dataclass, replace
from typing import Any, ClassVar

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.optimize import minimize

from ringrail._validation import Interval, StrOptions
from ringrail.errors import InvalidParameterError
from ringrail.learners import preprocess
from ringrail.learners.base import BaseLearner, register_learner
from ringrail.learners.dmm import DonutMixtureModel, escape_directions
from ringrail.learners.failures import (
    FailureSamples,
    HingeAvoid,
    PaperAvoid,
    SideAvoid,
    danger_directions,
    default_margin,
    kernel_reference,
    near_in_time,
    transported,
)
from ringrail.learners.gmm import GMM_CONSTRAINTS, fit_gmr
from ringrail.learners.objective import BandedQuadratic, diff1, diff1_T, diff2, diff2_T

__all__ = ["ProposedLearner", "ProposedObjective", "ObjectiveData"]

AVOID_MODES = ("side", "hinge", "paper")


@dataclass
class ObjectiveData:
    """Everything J needs, in standardised units (see the module doc).

    Attributes:
        targets: (weight, target) pairs of the imitation terms: weight a number or shape
            (T,) (per time step), target shape (T, Q).
        alpha4: smoothness weight.
        alpha5: gradient-alignment weight.
        ref_diff: shape (T-1, Q) reference first differences for J_grad.
        diff_weight: shape (T-1,) weight of each difference (0 where no reference).
        avoid: the failure term (:mod:`ringrail.learners.failures`), or None.
    """

    targets: list
    alpha4: float
    alpha5: float
    ref_diff: np.ndarray
    diff_weight: np.ndarray
    avoid: SideAvoid | HingeAvoid | PaperAvoid | None = None


class ProposedObjective:
    """J(X) and its analytic gradient on a fixed grid (all arrays standardised).

    Args:
        data: the terms' data.
    """

    def __init__(self, data: ObjectiveData):
        self.data = data
        self.T = T = data.targets[0][1].shape[0]
        # Per-step weights (T, 1), so that every term below broadcasts the same way.
        self.targets = [
            (np.broadcast_to(np.asarray(w, float), (T,))[:, None], m) for w, m in data.targets
        ]
        h = 1.0 / (T - 1)
        self.c4 = data.alpha4 * h**-4
        self.c5 = data.alpha5 * h**-2
        self.avoid = data.avoid

    @property
    def use_avoid(self) -> bool:
        return self.avoid is not None

    def quadratic(self) -> BandedQuadratic:
        """The (T-scaled) quadratic part: J_quad = (1/T) [x^T A x - 2 b^T x + c]."""
        a = sum(w[:, 0] for w, _ in self.targets)
        return BandedQuadratic(self.T, a, self.c5, self.data.diff_weight, self.c4)

    def quadratic_rhs(self):
        """b of :meth:`quadratic` (T, Q)."""
        b = sum(w * m for w, m in self.targets)
        return b + self.c5 * diff1_T(self.data.diff_weight[:, None] * self.data.ref_diff, self.T)

    def terms(self, X):
        """Dict of the four cost terms at X (T, Q) (for reports and tests)."""
        T = self.T
        out = {"imit": sum(np.sum(w * (X - m) ** 2) for w, m in self.targets) / T}
        out["avoid"] = self.avoid.value_and_grad(X)[0] if self.avoid is not None else 0.0
        out["smooth"] = self.c4 * np.sum(diff2(X) ** 2) / T
        r = diff1(X) - self.data.ref_diff
        out["grad"] = self.c5 * np.sum(self.data.diff_weight[:, None] * r**2) / T
        return out

    def value_and_grad(self, X):
        """J(X) and dJ/dX, both for X of shape (T, Q)."""
        T = self.T
        J = 0.0
        G = np.zeros_like(X)
        for w, m in self.targets:
            wr = w * (X - m)
            J += np.sum(wr * (X - m)) / T
            G += 2.0 / T * wr
        if self.c4:
            d2 = diff2(X)
            J += self.c4 * np.sum(d2 * d2) / T
            G += 2.0 * self.c4 / T * diff2_T(d2, T)
        if self.c5:
            r = diff1(X) - self.data.ref_diff
            wr = self.data.diff_weight[:, None] * r
            J += self.c5 * np.sum(wr * r) / T
            G += 2.0 * self.c5 / T * diff1_T(wr, T)
        if self.avoid is not None:  # use_avoid, spelt so that mypy narrows it
            Ja, Ga = self.avoid.value_and_grad(X)
            J += Ja
            G += Ga
        return J, G


def optimise(objective: ProposedObjective, max_iter: int, tol: float):
    """Minimise with L-BFGS-B in the preconditioned variables; returns (X, scipy result)."""
    T = objective.T
    quad = objective.quadratic()
    X0 = quad.solve(objective.quadratic_rhs())
    if not objective.use_avoid:
        return X0, None  # the quadratic minimiser is exact
    Q = X0.shape[1]

    def fun(u):
        X = quad.to_x(u.reshape(T, Q))
        J, G = objective.value_and_grad(X)
        return J, quad.grad_to_u(G).ravel()

    res = minimize(
        fun,
        quad.to_u(X0).ravel(),
        jac=True,
        method="L-BFGS-B",
        options={"maxiter": max_iter, "ftol": tol, "gtol": 1e-10},
    )
    return quad.to_x(res.x.reshape(T, Q)), res


@register_learner("proposed")
class ProposedLearner(BaseLearner):
    """GMM (successes) + DMM (failures) + J = J_imit + J_avoid + J_smooth + J_grad.

    Args:
        alpha1: weight of |X - m_s|^2 (default 1.0).
        alpha2: weight of |X - m_f|^2, the DMM mode (default 0.0: measured on the 2-D
            study's development seeds, the mode jumps between the donut mixture's
            components when the demos are time-warped and pulled the reproduction off
            (proposed at or below TLFSD in 7 / 20 sine seeds with 0.1, 20 / 20 with 0);
            0.1 was 0.0006 better on the main scenario; the ring's sets do not change).
        alpha3: weight of the failure avoidance term (default 1000.0).
        alpha4: weight of the smoothness term, an integral of |X''|^2 (default 1e-8).
        alpha5: weight of the gradient alignment, an integral of |X' - x'|^2 (default 1e-3).
        grad_smoothing: std, in normalised time, of the Gaussian low-pass applied to
            the demos' mean velocity used by J_grad (default 0.005; 0 = none).
        avoid: "side" (default: one-sided half-spaces on the side each failure deviated
            to, :mod:`ringrail.learners.failures`), "hinge" (the previous distance
            hinge) or "paper" (the study's printed term).
        margin: "side" only: how far behind each failure point the reproduction must
            stay, in data units (for the ring, e.g. the nominal clearance 0.003 m), or
            None (default) for the data-driven margin
            (:func:`ringrail.learners.failures.default_margin`).
        d_max: "hinge"/"paper" only: their margin in data units, or None for half the
            median distance of the failure points from the prior.
        epsilon: DMM exploration in [0, 1] (default 1.0).
        time_window: half-width, in normalised time, of "near in time" (default 0.01:
            on a tight bend the danger direction turns within a few percent of the
            task, 0.05 let constraints of the bend's two ends push the ring off the
            wire); the DMM's escape directions use a kernel of std max(time_window, 0.05).
        n_near: failure points per time step for the failure term (default 32).
        register_failed: warp each failed demo in time onto m_s before anything is
            learnt from it (:func:`ringrail.learners.preprocess.register_warp` on its
            non-failed steps, away from the failed stretches): True, False, or None
            (default) = only when the demos were aligned linearly (``align`` "linear",
            or "auto" with Q = 1), i.e. when nothing matched their pace. Without it, a
            failed demo that ran ahead of the successes has its failure offsets measured
            at the wrong phase: on the 2-D study's time-warped development seeds 0-39
            proposed <= tlfsd in 37 / 31 of 40 (sine / cosine) without, 40 / 39 with.
        max_components, reg_covar, bic_samples: GMM settings for both mixtures
            (defaults 40, 1e-6, 2000).
        n_components: fix K of both mixtures instead of BIC (default None).
        max_iter: L-BFGS-B iteration cap (default 500).
        tol: L-BFGS-B relative tolerance on J (default 1e-10).
        align, dtw_band, n_samples, random_state: see :class:`BaseLearner`.

    Fitted attributes: ``trajectory_`` (T, Q) standardised solution, ``m_s_``,
    ``m_f_`` ((T, Q) in data units or None), ``margin_`` (data units; the margin or
    d_max in use), ``costs_`` (the four terms at the solution), ``n_iter_``,
    ``optimize_seconds_``, ``success_gmr_`` (GMR of the prior, standardised units, or
    None), ``dmm_`` (the fitted DonutMixtureModel, or None without failed demos),
    ``failure_points_`` (F, Q) data units, ``failure_t_`` (F,) their normalised times,
    ``failure_demo_`` (F,) the demo each comes from, ``danger_directions_`` (F, Q) unit vectors
    ("side"), ``referenced_`` (F,) bool: the direction came from non-failed samples,
    ``warps_`` ({demo index: (T,) prior time of each of its grid steps} for the
    registered failed demos, or None).
    """

    _parameter_constraints: ClassVar[dict[str, list[Any]]] = {
        **BaseLearner._parameter_constraints,
        **GMM_CONSTRAINTS,
        **{
            name: [Interval(numbers.Real, 0, None, closed="left")]
            for name in ("alpha1", "alpha2", "alpha3", "alpha4", "alpha5", "grad_smoothing")
        },
        "avoid": [StrOptions(AVOID_MODES)],
        "margin": [Interval(numbers.Real, 0, None, closed="neither"), None],
        "d_max": [Interval(numbers.Real, 0, None, closed="neither"), None],
        "epsilon": [Interval(numbers.Real, 0, 1, closed="both")],
        "time_window": [Interval(numbers.Real, 0, None, closed="neither")],
        "n_near": [Interval(numbers.Integral, 1, None, closed="left")],
        "register_failed": ["boolean", None],
        "max_iter": [Interval(numbers.Integral, 1, None, closed="left")],
        "tol": [Interval(numbers.Real, 0, None, closed="neither")],
    }

    def __init__(
        self,
        alpha1: float = 1.0,
        alpha2: float = 0.0,
        alpha3: float = 1000.0,
        alpha4: float = 1e-8,
        alpha5: float = 1e-3,
        grad_smoothing: float = 0.005,
        avoid: str = "side",
        margin=None,
        d_max=None,
        epsilon: float = 1.0,
        time_window: float = 0.01,
        n_near: int = 32,
        register_failed: bool | None = None,
        max_components: int = 40,
        reg_covar: float = 1e-6,
        bic_samples: int = 2000,
        n_components=None,
        max_iter: int = 500,
        tol: float = 1e-10,
        align: str = "auto",
        dtw_band: float | None = 0.1,
        n_samples=None,
        random_state=None,
    ):
        self.alpha1 = alpha1
        self.alpha2 = alpha2
        self.alpha3 = alpha3
        self.alpha4 = alpha4
        self.alpha5 = alpha5
        self.grad_smoothing = grad_smoothing
        self.avoid = avoid
        self.margin = margin
        self.d_max = d_max
        self.epsilon = epsilon
        self.time_window = time_window
        self.n_near = n_near
        self.register_failed = register_failed
        self.max_components = max_components
        self.reg_covar = reg_covar
        self.bic_samples = bic_samples
        self.n_components = n_components
        self.max_iter = max_iter
        self.tol = tol
        self.align = align
        self.dtw_band = dtw_band
        self.n_samples = n_samples
        self.random_state = random_state

    def _validate_params(self):
        super()._validate_params()
        if self.alpha1 + self.alpha2 <= 0:
            raise InvalidParameterError(
                f"alpha1 + alpha2 must be > 0, got alpha1={self.alpha1!r}, alpha2={self.alpha2!r}"
            )

    def _fit_aligned(self, Z, aligned, rng):
        labels, t = aligned.labels, aligned.t
        N, T, Q = Z.shape
        failed = labels.any(axis=1)
        # Failure points: the failed raw samples at their matched times (not the warp's
        # averages, see preprocess.AlignedDemos), standardised like Z.
        fails = FailureSamples(
            t=np.asarray(aligned.failure_t, float),
            x=(np.asarray(aligned.failure_x, float).reshape(-1, Q) - self.center_) / self.scale_,
            demo=np.asarray(aligned.failure_demo, int),
            index=np.asarray(aligned.failure_index, int),
        )
        m_s = self._fit_prior(Z, labels, t, rng)
        self.warps_ = None
        if m_s is not None and failed.any() and self._registers(aligned):
            Z, labels, fails = self._register_failed(Z, labels, fails, m_s)
        targets, m_f = self._imitation_targets(Z, labels, t, rng, m_s)
        prior = m_s if m_s is not None else m_f

        self.danger_directions_ = np.zeros((0, Q))
        self.referenced_ = np.zeros(0, dtype=bool)
        avoid, margin = None, 0.0
        if len(fails) and self.alpha3 > 0:
            avoid, margin = self._avoid_term(fails, Z, labels, t, prior)
        ref_diff, diff_weight = self._grad_reference(Z, labels)
        obj = ProposedObjective(
            ObjectiveData(targets, self.alpha4, self.alpha5, ref_diff, diff_weight, avoid)
        )
        t0 = time.perf_counter()
        X, res = optimise(obj, self.max_iter, self.tol)
        self.optimize_seconds_ = time.perf_counter() - t0
        self.trajectory_ = X
        self.objective_ = obj
        self.costs_ = obj.terms(X)
        self.n_iter_ = 0 if res is None else int(res.nit)
        self.optimizer_message_ = "quadratic: exact solve" if res is None else str(res.message)
        self.m_s_ = None if m_s is None else self._unscale(m_s)
        self.m_f_ = None if m_f is None else self._unscale(m_f)
        self.margin_ = margin * self.scale_
        self.failure_points_ = self._unscale(fails.x) if len(fails) else np.zeros((0, Q))
        self.failure_t_ = fails.t
        self.failure_demo_ = fails.demo

    def _registers(self, aligned) -> bool:
        """Whether the failed demos are registered to the prior (see ``register_failed``)."""
        if self.register_failed is None:
            return aligned.reference < 0  # linear alignment: nothing matched their pace
        return bool(self.register_failed)

    def _register_failed(self, Z, labels, fails, m_s):
        """The failed demos warped in time onto the prior m_s (:func:`register_warp` on
        their guarded non-failed steps), their labels, and the failure times mapped."""
        Z, labels = Z.copy(), labels.copy()
        t_new = fails.t.copy()
        self.warps_ = {}
        for n in np.flatnonzero(labels.any(axis=1)):
            g = preprocess.register_warp(m_s, Z[n], preprocess.guard_mask(labels[n]))
            Z[n], labels[n] = preprocess.apply_warp(Z[n], labels[n], g)
            mine = fails.demo == n
            t_new[mine] = np.interp(fails.t[mine], np.linspace(0.0, 1.0, len(g)), g)
            self.warps_[int(n)] = g
        return Z, labels, replace(fails, t=t_new)

    def _imitation_targets(self, Z, labels, t, rng, m_s):
        """J_imit's (weight, target) pairs and m_f (standardised, (T, Q) or None)."""
        T = len(t)
        failed = labels.any(axis=1)
        self.dmm_ = None  # a refit on a set without failures must not keep an old DMM
        m_f = self._fit_dmm(Z, labels, t, rng) if failed.any() else None
        targets: list[tuple[float | np.ndarray, np.ndarray]] = []
        if m_s is not None and self.alpha1 > 0:
            targets.append((self.alpha1, m_s))
        if m_f is not None and self.alpha2 > 0:
            # The DMM mode is evidence of a good state only where the failed demos did
            # not fail: weighting it by their local share of non-failed samples stops it
            # pulling the reproduction towards the failures (on the 2-D study's crest,
            # by ~alpha2 / (alpha1 + alpha2) of the bump).
            share = kernel_reference(Z[failed], labels[failed], t, self.time_window)[2]
            w2 = self.alpha2 * share if m_s is not None else np.full(T, float(self.alpha2))
            targets.append((w2, m_f))
        if not targets:  # e.g. alpha2 = 0 and every step failed: imitate the DMM mode anyway
            targets.append((self.alpha1 + self.alpha2, m_f if m_f is not None else m_s))
        return targets, m_f

    def _avoid_term(self, fails, Z, labels, t, prior):
        """The failure term of ``self.avoid`` and its margin (standardised units)."""
        T = len(t)
        if self.avoid == "paper":
            d_max = self._d_max(fails, t, prior)
            return PaperAvoid(fails.x, d_max, self.alpha3 / (T * len(fails))), d_max
        near = near_in_time(fails.t, t, self.time_window, self.n_near)
        valid = near < len(fails)
        safe = np.minimum(near, len(fails) - 1)
        lag = (t[:, None] - fails.t[safe]) / self.time_window
        points = transported(fails, near, t, prior)
        # A constant weight per pair (not a mean over the pairs found): failures far
        # from X must not dilute the push of the ones it violates.
        weights = self.alpha3 / T * valid / float(self.n_near)
        if self.avoid == "hinge":
            d_max = self._d_max(fails, t, prior)
            return HingeAvoid(points, lag, weights, d_max), d_max
        normals, referenced = danger_directions(fails, Z, labels, t, prior)
        self.danger_directions_ = normals
        self.referenced_ = referenced
        if self.margin is not None:
            margin = float(self.margin) / self.scale_
        else:
            margin = default_margin(fails, normals, referenced, Z, labels, t)
        # The push fades out towards the edge of the time window.
        weights = weights * np.clip(1.0 - lag**2, 0.0, None)
        return SideAvoid(points, normals[safe], weights, margin), margin

    def _fit_prior(self, Z, labels, t, rng):
        """m_s(t) (T, Q) from the successes (see the module doc), or None."""
        N, T, Q = Z.shape
        succ = ~labels.any(axis=1)
        tt = np.broadcast_to(t, (N, T))
        self.success_gmr_ = None
        if succ.any():
            self.success_gmr_ = fit_gmr(
                self.gmm_settings(), tt[succ].ravel(), Z[succ].reshape(-1, Q), rng
            )[0]
        elif (~labels).sum() >= 2 * (Q + 1):
            # No successful demo: the failed demos' non-failed steps. Where every demo
            # failed at once, the GMR would extrapolate its local linear pieces across
            # the gap (on the ring, centimetres off for a 10 % gap), so those steps
            # contribute all their samples: the failures' spread, centred near the path.
            ok = ~labels
            ok[:, ~ok.any(axis=0)] = True
            self.success_gmr_ = fit_gmr(self.gmm_settings(), tt[ok], Z[ok], rng)[0]
        return None if self.success_gmr_ is None else self.success_gmr_.predict(t)

    def _fit_dmm(self, Z, labels, t, rng):
        """m_f(t) (T, Q): the donut mode over the failed demos."""
        N, T, Q = Z.shape
        failed = labels.any(axis=1)
        self.dmm_ = DonutMixtureModel(
            epsilon=self.epsilon,
            max_components=self.max_components,
            reg_covar=self.reg_covar,
            bic_samples=self.bic_samples,
            n_components=self.n_components,
            # The escape direction is a kernel average of samples near t: a floor on its
            # width keeps a narrow hinge window from making it rest on a few samples.
            time_window=max(self.time_window, 0.05),
            random_state=rng,
        ).fit(np.broadcast_to(t, (N, T))[failed].ravel(), Z[failed].reshape(-1, Q))
        return self.dmm_.mode_trajectory(t, escape_directions(Z, labels, self.dmm_.time_window))

    def _d_max(self, fails, t, prior) -> float:
        """d_max of "hinge"/"paper" in standardised units (explicit, or half the median
        distance of the failure points from the prior)."""
        if self.d_max is not None:
            return float(self.d_max) / self.scale_
        at = np.stack([np.interp(fails.t, t, prior[:, q]) for q in range(prior.shape[1])], axis=1)
        d_max = 0.5 * float(np.median(np.linalg.norm(fails.x - at, axis=1)))
        return d_max if d_max > 0 else 1e-3  # failures exactly on the prior: a tiny margin

    def _grad_reference(self, Z, labels):
        """J_grad's reference first differences (T-1, Q) and their weights (T-1,)."""
        N, T, Q = Z.shape
        succ = ~labels.any(axis=1)
        dZ = np.diff(Z, axis=1)  # (N, T-1, Q)
        if succ.any():
            use = np.broadcast_to(succ[:, None], (N, T - 1))
        else:  # the non-failed steps, with the same gap rule as the prior
            use = ~(labels[:, 1:] | labels[:, :-1])
            use[:, ~use.any(axis=0)] = True
        cnt = use.sum(axis=0)
        ref = np.einsum("nt,ntq->tq", use, dZ) / np.maximum(cnt, 1)[:, None]
        if self.grad_smoothing > 0 and T > 3:
            # Low-pass the reference velocity: J_grad would otherwise copy the demos'
            # tremor into the reproduction (on the rail, ~15x the jerk).
            ref = gaussian_filter1d(ref, self.grad_smoothing * (T - 1), axis=0, mode="nearest")
        return ref, (cnt > 0).astype(float)
