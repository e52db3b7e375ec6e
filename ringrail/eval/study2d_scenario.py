"""The 2-D study's scenario generator and metrics (see :mod:`ringrail.eval.study2d`).

:func:`generate_scenario` draws one seeded data set (sine or cosine demonstrations, some
leaving the safety band, with per-step labels); :func:`reproduction_metrics` scores a
reproduction against the ground truth; :func:`success_mean_metrics` is the no-learning
reference. The generator and its draw order are documented in :mod:`ringrail.eval.study2d`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ringrail._validation import check_random_state
from ringrail.errors import InvalidParameterError

__all__ = [
    "METRICS",
    "PATTERNS",
    "Scenario",
    "ScenarioConfig",
    "band_labels",
    "generate_scenario",
    "reproduction_metrics",
    "success_mean_metrics",
]

PATTERNS = ("sine", "cosine")
METRICS = ("rmse", "violation", "max_excursion")


# --------------------------------------------------------------------------- scenario


@dataclass(frozen=True)
class ScenarioConfig:
    """Parameters of one synthetic scenario (see the module docstring).

    Attributes:
        pattern: ``"sine"`` or ``"cosine"``.
        n_demos: Number of demonstrations (the study used six).
        n_failed: How many of them contain a failure segment, ``0..n_demos``.
        n_steps: Samples per demonstration.
        amplitude: Ground-truth amplitude ``A``.
        periods: Number of periods ``p`` over normalised time ``[0, 1]``.
        band: Half-width ``b`` of the safety band around the ground truth.
        amplitude_jitter: Relative std of each demo's amplitude.
        smooth_noise: RMS of each demo's smooth (three-sinusoid) deviation.
        white_noise: Std of each demo's white noise.
        bump_height: ``(low, high)`` of the uniform failure-bump height.
        bump_width: ``(low, high)`` of the uniform failure-bump std (normalised time).
        bump_jitter: Std of the bump centre around ``failure_centre``.
        failure_centre: Centre of the failure-prone segment; ``None`` = the pattern's
            hard segment (sine crest 0.25/p, cosine trough 0.5/p).
        failure_direction: ``"out"`` (away from zero, overshoot) or ``"in"`` (towards
            zero, undershoot); ``None`` = ``"out"`` for sine, ``"in"`` for cosine.
        time_warp: Each demo runs through the task at its own pace: its task phase is
            ``tau + w sin(pi tau) / pi`` at its normalised time ``tau``, with ``w``
            uniform in ``[-time_warp, time_warp]`` (0 = no warp, the default; < 1 keeps
            the phase monotone). The band and the bump live in task phase.
        length_jitter: Each demo has ``round(n_steps (1 + u))`` steps, ``u`` uniform in
            ``[-length_jitter, length_jitter]`` (0 = all ``n_steps``, the default).
    """

    pattern: str = "sine"
    n_demos: int = 6
    n_failed: int = 3
    n_steps: int = 200
    amplitude: float = 1.0
    periods: float = 1.0
    band: float = 0.15
    amplitude_jitter: float = 0.03
    smooth_noise: float = 0.02
    white_noise: float = 0.005
    bump_height: tuple[float, float] = (0.35, 0.55)
    bump_width: tuple[float, float] = (0.04, 0.07)
    bump_jitter: float = 0.03
    failure_centre: float | None = None
    failure_direction: str | None = None
    time_warp: float = 0.0
    length_jitter: float = 0.0

    def __post_init__(self) -> None:
        if self.pattern not in PATTERNS:
            raise InvalidParameterError(f"pattern must be one of {PATTERNS}, got {self.pattern!r}")
        for name in ("n_demos", "n_steps"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise InvalidParameterError(f"{name} must be a positive integer, got {value!r}")
        if self.n_steps < 10:
            raise InvalidParameterError(f"n_steps must be >= 10, got {self.n_steps!r}")
        n_failed = self.n_failed
        if (
            isinstance(n_failed, bool)
            or not isinstance(n_failed, (int, np.integer))
            or not 0 <= n_failed <= self.n_demos
        ):
            raise InvalidParameterError(
                f"n_failed must be an integer in 0..n_demos={self.n_demos}, got {n_failed!r}"
            )
        for name in ("amplitude", "periods", "band"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise InvalidParameterError(f"{name} must be a finite number > 0, got {value!r}")
        for name in ("amplitude_jitter", "smooth_noise", "white_noise", "bump_jitter"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise InvalidParameterError(f"{name} must be a finite number >= 0, got {value!r}")
        for name in ("bump_height", "bump_width"):
            value = getattr(self, name)
            ok = (
                isinstance(value, (tuple, list))
                and len(value) == 2
                and all(isinstance(v, (int, float)) and math.isfinite(v) for v in value)
                and 0 < value[0] <= value[1]
            )
            if not ok:
                raise InvalidParameterError(
                    f"{name} must be (low, high) with 0 < low <= high, got {value!r}"
                )
        if self.failure_centre is not None and not (
            isinstance(self.failure_centre, (int, float)) and 0.0 <= self.failure_centre <= 1.0
        ):
            raise InvalidParameterError(
                f"failure_centre must be None or in [0, 1], got {self.failure_centre!r}"
            )
        if not (isinstance(self.time_warp, (int, float)) and 0.0 <= self.time_warp < 1.0):
            raise InvalidParameterError(f"time_warp must be in [0, 1), got {self.time_warp!r}")
        if not (isinstance(self.length_jitter, (int, float)) and 0.0 <= self.length_jitter <= 0.5):
            raise InvalidParameterError(
                f"length_jitter must be in [0, 0.5], got {self.length_jitter!r}"
            )
        if self.failure_direction not in (None, "out", "in"):
            raise InvalidParameterError(
                f"failure_direction must be None, 'out' or 'in', got {self.failure_direction!r}"
            )

    @property
    def centre(self) -> float:
        """Centre of the failure-prone segment in normalised time."""
        if self.failure_centre is not None:
            return float(self.failure_centre)
        return (0.25 if self.pattern == "sine" else 0.5) / self.periods

    @property
    def direction(self) -> str:
        """``"out"`` or ``"in"``: where failure bumps push the curve."""
        if self.failure_direction is not None:
            return self.failure_direction
        return "out" if self.pattern == "sine" else "in"

    def ground_truth(self, t: np.ndarray) -> np.ndarray:
        """The reference curve.

        Args:
            t: Normalised times, any shape.

        Returns:
            ``g(t)``, same shape as ``t``.
        """
        phase = 2.0 * np.pi * self.periods * np.asarray(t, dtype=float)
        wave = np.sin(phase) if self.pattern == "sine" else np.cos(phase)
        return self.amplitude * wave


@dataclass
class Scenario:
    """One generated data set.

    Attributes:
        config: The generating parameters.
        seed: The ``random_state`` it was drawn with (``None`` if a Generator was given).
        t: Per demo, its own normalised times, shape ``(T_i,)``.
        X: Per demo, positions, shape ``(T_i, 1)``.
        labels: Per demo, per-step failure labels ``|X - g(phase)| > band``, shape ``(T_i,)``.
        failed_demos: Indices of the demos given a failure bump.
        phase: Per demo, the task phase of each step, shape ``(T_i,)``; equal to ``t``
            unless ``config.time_warp > 0``.
    """

    config: ScenarioConfig
    seed: int | None
    t: list[np.ndarray]
    X: list[np.ndarray]
    labels: list[np.ndarray]
    failed_demos: tuple[int, ...]
    phase: list[np.ndarray] = field(default_factory=list)

    def ground_truth(self, t: np.ndarray) -> np.ndarray:
        """``g(t)`` of the scenario's pattern (see :meth:`ScenarioConfig.ground_truth`)."""
        return self.config.ground_truth(t)


def generate_scenario(
    config: ScenarioConfig | str = "sine",
    random_state: int | np.random.Generator | None = None,
    **overrides: Any,
) -> Scenario:
    """Draw one scenario: demos, their per-step labels and which demos failed.

    Args:
        config: A :class:`ScenarioConfig`, or a pattern name (``"sine"``/``"cosine"``)
            for the default configuration of that pattern.
        random_state: ``None``, an int seed, or a ``numpy.random.Generator`` that every
            draw comes from.
        **overrides: Fields of :class:`ScenarioConfig` to replace.

    Returns:
        The scenario; ``X[i]`` has shape ``(n_steps, 1)``.

    Raises:
        ValueError: On an unknown pattern or an invalid parameter.
    """
    if isinstance(config, str):
        config = ScenarioConfig(pattern=config, **overrides)
    elif isinstance(config, ScenarioConfig):
        config = replace(config, **overrides) if overrides else config
    else:
        raise InvalidParameterError(
            f"config must be a ScenarioConfig or a pattern name, got {config!r}"
        )
    seed = int(random_state) if isinstance(random_state, (int, np.integer)) else None
    rng = check_random_state(random_state)
    n, T = config.n_demos, config.n_steps
    t = np.linspace(0.0, 1.0, T)
    g = config.ground_truth(t)

    # Every draw happens whatever n_failed is, in a fixed order, so that the same seed
    # gives the same noise and nested failed sets across the sensitivity study.
    order = rng.permutation(n)
    amp = 1.0 + config.amplitude_jitter * rng.standard_normal(n)
    freqs = rng.uniform(0.5, 3.0, size=(n, 3))
    phases = rng.uniform(0.0, 2.0 * np.pi, size=(n, 3))
    weights = rng.standard_normal((n, 3))
    white = rng.standard_normal((n, T))
    heights = rng.uniform(*config.bump_height, size=n)
    widths = rng.uniform(*config.bump_width, size=n)
    centres = config.centre + config.bump_jitter * rng.standard_normal(n)
    # Drawn last, and only when asked for, so the default scenarios stay as they were.
    warps = (
        rng.uniform(-config.time_warp, config.time_warp, size=n)
        if config.time_warp
        else np.zeros(n)
    )
    lengths = np.full(n, T)
    if config.length_jitter:
        lengths = np.rint(
            T * (1.0 + rng.uniform(-config.length_jitter, config.length_jitter, size=n))
        ).astype(int)
        lengths = np.maximum(lengths, 10)
        white = rng.standard_normal((n, int(lengths.max())))

    failed = tuple(sorted(int(i) for i in order[: config.n_failed]))
    # Sign of the bump: "out" pushes away from zero at the segment (overshoot), "in" towards it.
    g_centre = float(config.ground_truth(config.centre))
    outward = 1.0 if g_centre >= 0 else -1.0
    sign = outward if config.direction == "out" else -outward

    X, labels, ts, phs = [], [], [], []
    for i in range(n):
        tau = t if lengths[i] == T else np.linspace(0.0, 1.0, lengths[i])
        phase = tau + warps[i] * np.sin(np.pi * tau) / np.pi if warps[i] else tau
        # Three sinusoids with unit-variance weights have mean square 3/2; scale to the RMS asked.
        smooth = (
            weights[i] @ np.sin(2.0 * np.pi * freqs[i][:, None] * tau + phases[i][:, None])
        ) * (config.smooth_noise / math.sqrt(1.5))
        g_i = g if phase is t else config.ground_truth(phase)
        y = amp[i] * g_i + smooth + config.white_noise * white[i, : tau.shape[0]]
        if i in failed:
            y = y + sign * heights[i] * np.exp(-0.5 * ((phase - centres[i]) / widths[i]) ** 2)
        X.append(y[:, None])
        labels.append(band_labels(y, phase, config))
        ts.append(tau.copy())
        phs.append(np.array(phase, dtype=float))
    return Scenario(
        config=config, seed=seed, t=ts, X=X, labels=labels, failed_demos=failed, phase=phs
    )


def band_labels(y: np.ndarray, t: np.ndarray, config: ScenarioConfig) -> np.ndarray:
    """Per-step failure labels: strictly outside the band around the ground truth.

    Args:
        y: Positions, shape ``(T,)`` or ``(T, 1)``.
        t: Normalised times, shape ``(T,)``.
        config: Gives the ground truth and the band half-width.

    Returns:
        Bool array, shape ``(T,)``.
    """
    y = np.asarray(y, dtype=float).reshape(-1)
    return np.abs(y - config.ground_truth(t)) > config.band


# ---------------------------------------------------------------------------- metrics


def reproduction_metrics(Y: np.ndarray, config: ScenarioConfig) -> dict[str, float]:
    """RMSE, band-violation fraction and maximum excursion of a reproduction.

    Args:
        Y: Reproduction on ``t = linspace(0, 1, n)``, shape ``(n, 1)`` or ``(n,)``.
        config: Gives the ground truth and the band.

    Returns:
        ``{"rmse", "violation", "max_excursion"}``; ``violation`` is the fraction of
        steps with ``|Y - g| > band``; ``max_excursion`` is ``max |Y - g|``.

    Raises:
        ValueError: If ``Y`` is not one column of at least two finite values.
    """
    Y = np.asarray(Y, dtype=float)
    if Y.ndim == 2 and Y.shape[1] == 1:
        Y = Y[:, 0]
    if Y.ndim != 1 or Y.shape[0] < 2:
        raise InvalidParameterError(
            f"Y must have shape (n, 1) or (n,) with n >= 2, got shape {Y.shape!r}"
        )
    if not np.all(np.isfinite(Y)):
        raise InvalidParameterError(
            f"Y must be finite, got {int(np.sum(~np.isfinite(Y)))} non-finite values"
        )
    dev = np.abs(Y - config.ground_truth(np.linspace(0.0, 1.0, Y.shape[0])))
    return {
        "rmse": float(np.sqrt(np.mean(dev**2))),
        "violation": float(np.mean(dev > config.band)),
        "max_excursion": float(dev.max()),
    }


def success_mean_metrics(scenario: Scenario) -> dict[str, Any]:
    """Metrics of the plain mean of the demos without a failed step (no learning).

    A reference floor: what an oracle that drops every failed demo and averages the
    rest achieves; a learner cannot be expected to beat the noise left in that mean.
    """
    n = scenario.config.n_steps
    grid = np.linspace(0.0, 1.0, n)
    # Demos may differ in length: average them on a common normalised-time grid.
    ok = [
        np.interp(grid, t, x[:, 0])
        for t, x, lab in zip(scenario.t, scenario.X, scenario.labels)
        if not lab.any()
    ]
    if not ok:
        res: dict[str, Any] = {m: float("nan") for m in METRICS}
        res["error"] = "no successful demo"
    else:
        res = reproduction_metrics(np.mean(ok, axis=0)[:, None], scenario.config)
        res["error"] = None
    res["seconds"] = 0.0
    return res
