"""The study's 2-D simulation (its section 4.1, Fig. 3): sine and cosine with failed demos.

The study learns a 1-D signal over time from six synthetic demonstrations, some of which
leave a safety band around the ground truth, and reports the RMSE of each method's
reproduction against the ground truth (sine: proposed 0.021, GMM 0.202, TLFSD 0.081;
cosine: proposed 0.123, GMM 0.173, TLFSD 0.244). It gives one run and no generator. This
module gives a documented, seeded generator, runs the three learners on identical data
over many seeds, and reports the spread, a sensitivity to the number of failed demos and
an ablation of the proposed cost.

Scenario generator (:func:`generate_scenario`), all times normalised to ``t in [0, 1]``:

* **Ground truth** ``g(t) = A sin(2 pi p t)`` (``"sine"``) or ``A cos(2 pi p t)``
  (``"cosine"``) with amplitude ``A = 1`` and ``p = 1`` period.
* **Band**: the tube ``|y - g(t)| <= b`` with half-width ``b = 0.15``. The per-step
  failure label is exactly ``|y_t - g(t_t)| > b`` (strictly outside the band); a demo
  failed if any of its steps is labelled.
* **Every demo** (six, ``T = 200`` steps each) is the ground truth with its own amplitude
  ``A (1 + 0.03 z)``, plus a smooth deviation (three sinusoids of random frequency in
  0.5..3 cycles and random phase, RMS 0.02) and white noise (std 0.005). These stay far
  inside the band, so successful demos carry no label.
* **Failed demos** (three of six by default; which ones is a seeded draw) add a smooth
  Gaussian bump of height 0.35..0.55 (2.3..3.7 b) and width (std) 0.04..0.07 centred on
  the task's "hard" segment with a jitter of 0.03: for the sine, the crest at t = 0.25,
  pushed *outwards* (overshoot); for the cosine, the trough at t = 0.5, pushed *inwards*
  (the operator cuts the turn short, an undershoot). The bump leaves the band, so the
  steps around it are labelled failures; the rest of a failed demo is labelled fine.

Optional, off by default (held-out variants; ``--scenario`` on the command line): a
per-demo time warp (``time_warp``: the task phase runs ahead or behind the demo's own
clock, the band and the bump living in task phase) and per-demo lengths
(``length_jitter``). Any field of :class:`ScenarioConfig` can be changed the same way.

Draw order does not depend on the number of failed demos: the demos' noise is the same
for a given seed whatever ``n_failed`` is, and the failed sets are nested (the first
``n_failed`` of one seeded permutation), so the sensitivity study changes one thing only.

Metrics of a reproduction ``Y`` of shape ``(n, 1)`` on ``t = linspace(0, 1, n)``:
``rmse = sqrt(mean((Y - g)^2))``; ``violation`` = fraction of steps with
``|Y - g| > b``; ``max_excursion = max |Y - g|`` (compare with ``b``).

Learners (:mod:`ringrail.learners`) take ``X`` = list of ``(T_i, 1)`` arrays (time is the
implicit input) and per-step ``labels``; ``"gmm"`` is the study's baseline "trained on
all demonstrations without distinguishing failures", so it is fitted with every label
``False``; ``"tlfsd"`` and ``"proposed"`` see the true labels. Learners run with their own
defaults unless the caller passes keyword arguments.

Outputs of :func:`run_study` in ``out``: ``study2d_figure.png``, ``table.md``,
``results.json``, ``sensitivity.md``, ``sensitivity.json``, ``study2d_sensitivity.png``,
``ablation.md`` and ``ablation.json`` (all written atomically by
:mod:`ringrail.eval.study2d_report`, which holds the tables and figures; its public
functions are also reachable from this module).
"""

from __future__ import annotations

import math
import os
import platform
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np


PATTERNS = ("sine", "cosine")
METHODS = ("gmm", "tlfsd", "proposed")
METRICS = ("rmse", "violation", "max_excursion")

#: RMSE the study reports (its section 4.1); one run, unknown generator.
STUDY_RMSE = {
    "sine": {"proposed": 0.021, "gmm": 0.202, "tlfsd": 0.081},
    "cosine": {"proposed": 0.123, "gmm": 0.173, "tlfsd": 0.244},
}

#: The seed shown in the figure and the "study-like" table. Fixed to 0 before any
#: result was seen (not picked for looking good); its scenario has the default three
#: failed demos of six, like the study's "subset".
STUDY_SEED = 0

#: Ablation of the proposed cost: name -> keyword arguments given to the learner on top
#: of the caller's. ``alpha2..alpha5`` weigh the failure part of J_imit, J_avoid,
#: J_smooth and J_grad (the study's eqs. 11-14); ``avoid`` picks the printed eq. 12
#: (``"paper"``) or the one-sided near-in-time hinge (``"hinge"``); ``align`` picks DTW
#: alignment or plain linear resampling of the demos.
ABLATIONS: dict[str, dict[str, Any]] = {
    "full (defaults)": {},
    "no J_imit failure term (alpha2=0)": {"alpha2": 0.0},
    "no J_avoid (alpha3=0)": {"alpha3": 0.0},
    "no J_smooth (alpha4=0)": {"alpha4": 0.0},
    "no J_grad (alpha5=0)": {"alpha5": 0.0},
    'avoid="hinge"': {"avoid": "hinge"},
    'avoid="paper"': {"avoid": "paper"},
    # Not cost terms: the alignment of the demos before learning. These demos have no
    # time warp, so DTW can only add distortion; both are shown whatever the default is.
    'align="dtw"': {"align": "dtw"},
    'align="linear"': {"align": "linear"},
}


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
            raise ValueError(f"pattern must be one of {PATTERNS}, got {self.pattern!r}")
        for name in ("n_demos", "n_steps"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if self.n_steps < 10:
            raise ValueError(f"n_steps must be >= 10, got {self.n_steps!r}")
        n_failed = self.n_failed
        if isinstance(n_failed, bool) or not isinstance(n_failed, (int, np.integer)) or not 0 <= n_failed <= self.n_demos:
            raise ValueError(f"n_failed must be an integer in 0..n_demos={self.n_demos}, got {n_failed!r}")
        for name in ("amplitude", "periods", "band"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        for name in ("amplitude_jitter", "smooth_noise", "white_noise", "bump_jitter"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        for name in ("bump_height", "bump_width"):
            value = getattr(self, name)
            ok = (
                isinstance(value, (tuple, list))
                and len(value) == 2
                and all(isinstance(v, (int, float)) and math.isfinite(v) for v in value)
                and 0 < value[0] <= value[1]
            )
            if not ok:
                raise ValueError(f"{name} must be (low, high) with 0 < low <= high, got {value!r}")
        if self.failure_centre is not None and not (
            isinstance(self.failure_centre, (int, float)) and 0.0 <= self.failure_centre <= 1.0
        ):
            raise ValueError(f"failure_centre must be None or in [0, 1], got {self.failure_centre!r}")
        if not (isinstance(self.time_warp, (int, float)) and 0.0 <= self.time_warp < 1.0):
            raise ValueError(f"time_warp must be in [0, 1), got {self.time_warp!r}")
        if not (isinstance(self.length_jitter, (int, float)) and 0.0 <= self.length_jitter <= 0.5):
            raise ValueError(f"length_jitter must be in [0, 0.5], got {self.length_jitter!r}")
        if self.failure_direction not in (None, "out", "in"):
            raise ValueError(f"failure_direction must be None, 'out' or 'in', got {self.failure_direction!r}")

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


def _generator(random_state: None | int | np.random.Generator) -> np.random.Generator:
    if isinstance(random_state, np.random.Generator):
        return random_state
    if random_state is None or (
        isinstance(random_state, (int, np.integer)) and not isinstance(random_state, bool) and random_state >= 0
    ):
        return np.random.default_rng(random_state)
    raise ValueError(
        f"random_state must be None, a non-negative int or a numpy Generator, got {random_state!r}"
    )


def generate_scenario(
    config: ScenarioConfig | str = "sine",
    random_state: None | int | np.random.Generator = None,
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
        raise ValueError(f"config must be a ScenarioConfig or a pattern name, got {config!r}")
    seed = int(random_state) if isinstance(random_state, (int, np.integer)) else None
    rng = _generator(random_state)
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
    warps = rng.uniform(-config.time_warp, config.time_warp, size=n) if config.time_warp else np.zeros(n)
    lengths = np.full(n, T)
    if config.length_jitter:
        lengths = np.rint(T * (1.0 + rng.uniform(-config.length_jitter, config.length_jitter, size=n))).astype(int)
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
        smooth = (weights[i] @ np.sin(2.0 * np.pi * freqs[i][:, None] * tau + phases[i][:, None])) * (
            config.smooth_noise / math.sqrt(1.5)
        )
        g_i = g if phase is t else config.ground_truth(phase)
        y = amp[i] * g_i + smooth + config.white_noise * white[i, : tau.shape[0]]
        if i in failed:
            y = y + sign * heights[i] * np.exp(-0.5 * ((phase - centres[i]) / widths[i]) ** 2)
        X.append(y[:, None])
        labels.append(band_labels(y, phase, config))
        ts.append(tau.copy())
        phs.append(np.array(phase, dtype=float))
    return Scenario(config=config, seed=seed, t=ts, X=X, labels=labels, failed_demos=failed, phase=phs)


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
        raise ValueError(f"Y must have shape (n, 1) or (n,) with n >= 2, got shape {Y.shape!r}")
    if not np.all(np.isfinite(Y)):
        raise ValueError(f"Y must be finite, got {int(np.sum(~np.isfinite(Y)))} non-finite values")
    dev = np.abs(Y - config.ground_truth(np.linspace(0.0, 1.0, Y.shape[0])))
    return {
        "rmse": float(np.sqrt(np.mean(dev**2))),
        "violation": float(np.mean(dev > config.band)),
        "max_excursion": float(dev.max()),
    }


def summarise(values: Iterable[float]) -> dict[str, float | int]:
    """Mean, sample std (ddof=1; NaN for one value, as in :mod:`ringrail.eval.aggregate`),
    min, max and count of finite values.

    Non-finite values (a learner that raised) are counted in ``n_failed_runs``.
    """
    arr = np.asarray(list(values), dtype=float)
    ok = arr[np.isfinite(arr)]
    if ok.size == 0:
        return {"mean": float("nan"), "std": float("nan"), "min": float("nan"), "max": float("nan"),
                "n": 0, "n_failed_runs": int(arr.size)}
    return {
        "mean": float(ok.mean()),
        "std": float(ok.std(ddof=1)) if ok.size > 1 else float("nan"),
        "min": float(ok.min()),
        "max": float(ok.max()),
        "n": int(ok.size),
        "n_failed_runs": int(arr.size - ok.size),
    }


# ----------------------------------------------------------------------------- runner


LearnerFactory = Callable[..., Any]


def _default_factory(name: str, random_state: Any = None, **kwargs: Any) -> Any:
    from ringrail.learners import make_learner  # imported late: the learners are heavy

    return make_learner(name, random_state=random_state, **kwargs)


def run_method(
    method: str,
    scenario: Scenario,
    *,
    random_state: int | None = 0,
    learner_kwargs: Mapping[str, Any] | None = None,
    n_steps: int | None = None,
    learner_factory: LearnerFactory | None = None,
) -> dict[str, Any]:
    """Fit one learner on a scenario and score its reproduction.

    ``"gmm"`` is fitted with every label ``False`` (the study's baseline does not
    distinguish failures); other methods get the scenario's labels.

    Args:
        method: Learner name, e.g. ``"gmm"``, ``"tlfsd"``, ``"proposed"``.
        scenario: The data.
        random_state: Seed given to the learner.
        learner_kwargs: Constructor keyword arguments (default: the learner's defaults).
        n_steps: Reproduction length (default: the scenario's ``n_steps``).
        learner_factory: ``factory(name, random_state=..., **kwargs)`` returning an
            unfitted learner (default: :func:`ringrail.learners.make_learner`).

    Returns:
        ``{"rmse", "violation", "max_excursion", "seconds", "Y", "error"}``; ``Y`` has
        shape ``(n_steps, 1)``. If the learner raises ``ValueError`` (e.g. no
        successful demo left), the metrics are NaN, ``Y`` is ``None`` and ``error``
        holds the message, so one impossible cell does not abort a study.
    """
    factory = learner_factory or _default_factory
    n_out = scenario.config.n_steps if n_steps is None else int(n_steps)
    labels = scenario.labels
    if method == "gmm":
        labels = [np.zeros_like(lab) for lab in labels]
    start = time.perf_counter()
    try:
        learner = factory(method, random_state=random_state, **dict(learner_kwargs or {}))
        learner.fit([x.copy() for x in scenario.X], [lab.copy() for lab in labels])
        Y = np.asarray(learner.reproduce(n_out), dtype=float)
        if Y.shape != (n_out, 1):
            raise ValueError(f"{method!r}.reproduce({n_out}) returned shape {Y.shape!r}, expected {(n_out, 1)!r}")
        result: dict[str, Any] = reproduction_metrics(Y, scenario.config)
        result["error"] = None
    except ValueError as exc:  # includes RingRailError subclasses meant for bad input
        Y = None
        result = {m: float("nan") for m in METRICS}
        result["error"] = f"{type(exc).__name__}: {exc}"
    result["seconds"] = time.perf_counter() - start
    result["Y"] = Y
    return result


def _check_count(name: str, value: Any, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _check_names(name: str, values: Sequence[str], allowed: Sequence[str] | None) -> tuple[str, ...]:
    if isinstance(values, str):
        values = (values,)
    values = tuple(values)
    if not values:
        raise ValueError(f"{name} must not be empty, got {values!r}")
    if allowed is not None:
        for v in values:
            if v not in allowed:
                raise ValueError(f"{name} entries must be in {tuple(allowed)}, got {v!r}")
    return values


@dataclass
class StudyConfig:
    """What :func:`run_study` runs.

    Attributes:
        seeds: Number of seeds; seeds ``first_seed .. first_seed + seeds - 1``.
        first_seed: First seed.
        patterns: Subset of ``("sine", "cosine")``.
        methods: Learner names.
        n_steps: Demo and reproduction length.
        n_failed: Failed demos of the main table.
        study_seed: The seed drawn in the figure and the study-like table.
        learner_kwargs: Per method, constructor keyword arguments (default: none, i.e.
            the learners' own defaults).
        sensitivity: Run the 1..n_demos failed-demo sweep.
        sensitivity_seeds: Seeds of the sweep (default: ``seeds``).
        ablation: Run the ablation of the proposed cost.
        ablation_seeds: Seeds of the ablation (default: ``seeds``).
        ablations: Name -> extra keyword arguments of ``"proposed"``.
        scenario: Extra :class:`ScenarioConfig` fields (besides pattern, n_steps, n_failed).
    """

    seeds: int = 20
    first_seed: int = 0
    patterns: tuple[str, ...] = PATTERNS
    methods: tuple[str, ...] = METHODS
    n_steps: int = 200
    n_failed: int = 3
    study_seed: int = STUDY_SEED
    learner_kwargs: dict[str, dict[str, Any]] = field(default_factory=dict)
    sensitivity: bool = True
    sensitivity_seeds: int | None = None
    ablation: bool = True
    ablation_seeds: int | None = None
    ablations: dict[str, dict[str, Any]] = field(default_factory=lambda: dict(ABLATIONS))
    scenario: dict[str, Any] = field(default_factory=dict)

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first bad field."""
        _check_count("seeds", self.seeds)
        _check_count("first_seed", self.first_seed, minimum=0)
        _check_count("study_seed", self.study_seed, minimum=0)
        self.patterns = _check_names("patterns", self.patterns, PATTERNS)
        self.methods = _check_names("methods", self.methods, None)
        _check_count("n_steps", self.n_steps, minimum=10)
        for name in ("sensitivity_seeds", "ablation_seeds"):
            if getattr(self, name) is not None:
                _check_count(name, getattr(self, name))
        if not isinstance(self.learner_kwargs, Mapping):
            raise ValueError(f"learner_kwargs must map method -> kwargs, got {self.learner_kwargs!r}")
        if not isinstance(self.scenario, Mapping):
            raise ValueError(f"scenario must map ScenarioConfig fields to values, got {self.scenario!r}")
        known = set(ScenarioConfig.__dataclass_fields__) - {"pattern", "n_steps", "n_failed"}
        for key in self.scenario:
            if key not in known:
                raise ValueError(f"scenario fields must be in {sorted(known)}, got {key!r}")
        # Building a config checks the scenario values and n_failed early.
        for p in self.patterns:
            self.scenario_config(p, self.n_failed)

    def scenario_config(self, pattern: str, n_failed: int) -> ScenarioConfig:
        """The :class:`ScenarioConfig` of one cell."""
        return ScenarioConfig(pattern=pattern, n_steps=self.n_steps, n_failed=n_failed, **self.scenario)

    def seed_list(self, count: int | None = None) -> list[int]:
        """Seeds of the main table (or of a sweep of ``count`` seeds)."""
        return list(range(self.first_seed, self.first_seed + (self.seeds if count is None else count)))


def _run_cells(
    cells: list[tuple[str, Scenario, int, dict[str, Any]]],
    factory: LearnerFactory | None,
    jobs: int,
    progress: Callable[[str], None] | None,
) -> list[dict[str, Any]]:
    """Run ``(method, scenario, seed, kwargs)`` cells, in worker processes if ``jobs > 1``."""
    if jobs > 1 and len(cells) > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=jobs) as pool:
            futures = [
                pool.submit(run_method, m, sc, random_state=s, learner_kwargs=kw, learner_factory=factory)
                for m, sc, s, kw in cells
            ]
            out = []
            for k, fut in enumerate(futures):
                out.append(fut.result())
                if progress:
                    progress(f"{k + 1}/{len(cells)}")
            return out
    out = []
    for k, (m, sc, s, kw) in enumerate(cells):
        out.append(run_method(m, sc, random_state=s, learner_kwargs=kw, learner_factory=factory))
        if progress:
            progress(f"{k + 1}/{len(cells)} {sc.config.pattern} seed {s} {m}: rmse {out[-1]['rmse']:.4f}")
    return out


def _record(pattern: str, seed: int, method: str, res: Mapping[str, Any], **extra: Any) -> dict[str, Any]:
    row = {"pattern": pattern, "seed": seed, "method": method}
    row.update(extra)
    row.update({m: res[m] for m in METRICS})
    row["seconds"] = res["seconds"]
    row["error"] = res["error"]
    return row


def _aggregate(rows: list[dict[str, Any]], keys: Sequence[str]) -> list[dict[str, Any]]:
    """Group rows by ``keys`` (order of first appearance) and summarise each metric."""
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault(tuple(row[k] for k in keys), []).append(row)
    out = []
    for key, members in groups.items():
        entry = dict(zip(keys, key))
        for m in METRICS:
            entry[m] = summarise(r[m] for r in members)
        # How often the whole reproduction stayed inside the band (the study's claim).
        inside = [r["violation"] == 0.0 for r in members if np.isfinite(r["violation"])]
        entry["inside_band_fraction"] = float(np.mean(inside)) if inside else float("nan")
        entry["seconds"] = summarise(r["seconds"] for r in members)
        errors = sorted({r["error"] for r in members if r["error"]})
        entry["errors"] = errors
        out.append(entry)
    return out


def success_mean_metrics(scenario: Scenario) -> dict[str, Any]:
    """Metrics of the plain mean of the demos without a failed step (no learning).

    A reference floor: what an oracle that drops every failed demo and averages the
    rest achieves; a learner cannot be expected to beat the noise left in that mean.
    """
    n = scenario.config.n_steps
    grid = np.linspace(0.0, 1.0, n)
    # Demos may differ in length: average them on a common normalised-time grid.
    ok = [np.interp(grid, t, x[:, 0]) for t, x, lab in zip(scenario.t, scenario.X, scenario.labels) if not lab.any()]
    if not ok:
        res: dict[str, Any] = {m: float("nan") for m in METRICS}
        res["error"] = "no successful demo"
    else:
        res = reproduction_metrics(np.mean(ok, axis=0)[:, None], scenario.config)
        res["error"] = None
    res["seconds"] = 0.0
    return res


def paired_comparison(rows: Sequence[Mapping[str, Any]], reference: str = "proposed") -> list[dict[str, Any]]:
    """Seed-by-seed RMSE of ``reference`` against each other method (same data per seed).

    Returns:
        Per pattern and other method: ``wins`` (seeds where ``reference`` has the lower
        RMSE), ``n`` (seeds where both ran), and the median and geometric mean of
        ``rmse_other / rmse_reference`` (the study's "improves accuracy by x times").
    """
    by = {(r["pattern"], r["seed"], r["method"]): r["rmse"] for r in rows}
    patterns = list(dict.fromkeys(r["pattern"] for r in rows))
    methods = list(dict.fromkeys(r["method"] for r in rows))
    out = []
    if reference not in methods:
        return out
    for p in patterns:
        for m in methods:
            if m == reference:
                continue
            pairs = [
                (by[(p, s, reference)], by[(p, s, m)])
                for (pp, s, mm) in by
                if pp == p and mm == reference and (p, s, m) in by
            ]
            pairs = [(a, b) for a, b in pairs if math.isfinite(a) and math.isfinite(b) and a > 0]
            ratio = np.array([b / a for a, b in pairs])
            out.append({
                "pattern": p,
                "reference": reference,
                "other": m,
                "wins": int(sum(a < b for a, b in pairs)),
                "n": len(pairs),
                "median_ratio": float(np.median(ratio)) if pairs else float("nan"),
                "geomean_ratio": float(np.exp(np.mean(np.log(ratio)))) if pairs else float("nan"),
            })
    return out


def run_study(
    config: StudyConfig | None = None,
    out: str | os.PathLike | None = None,
    *,
    jobs: int = 1,
    learner_factory: LearnerFactory | None = None,
    progress: Callable[[str], None] | None = None,
    **overrides: Any,
) -> dict[str, Any]:
    """Run the 2-D study and (if ``out`` is given) write its figures and tables.

    Args:
        config: What to run (default :class:`StudyConfig`); ``overrides`` replace fields.
        out: Output directory, created if missing; ``None`` writes nothing.
        jobs: Worker processes (1 = in this process).
        learner_factory: See :func:`run_method`; for stand-ins and plugins.
        progress: Called with a short line after each fit.
        **overrides: :class:`StudyConfig` fields, e.g. ``seeds=5``.

    Returns:
        ``{"results": ..., "sensitivity": ... or None, "ablation": ... or None,
        "files": [paths written]}``, the same content as the JSON files; the study-like
        reproductions are under ``results["study_like"]["reproductions"]``.

    Raises:
        ValueError: On a bad argument (e.g. ``seeds < 1``, an unknown pattern), before
            any learner runs.
    """
    config = replace(config, **overrides) if config is not None else StudyConfig(**overrides)
    config.validate()
    jobs = _check_count("jobs", jobs)
    # Taken before any fit: the code that ran is the code at the start. The learners are
    # imported here (by _check_learners), before any worker is forked, so that every fit
    # of one study runs the same code even if the source changes on disk meanwhile.
    kwargs_of = {m: dict(config.learner_kwargs.get(m, {})) for m in config.methods}
    if learner_factory is None:
        _check_learners(config, kwargs_of)
    machine = machine_info()
    seeds = config.seed_list()
    if config.study_seed not in seeds:
        seeds_main = [config.study_seed] + seeds
    else:
        seeds_main = seeds

    # Main table: every method, every seed, both patterns, default number of failures.
    scenarios = {
        (p, s): generate_scenario(config.scenario_config(p, config.n_failed), random_state=s)
        for p in config.patterns
        for s in seeds_main
    }
    cells = [(m, scenarios[(p, s)], s, kwargs_of[m]) for p in config.patterns for s in seeds_main for m in config.methods]
    res = _run_cells(cells, learner_factory, jobs, progress)
    rows, study_like = [], {}
    for (m, sc, s, _), r in zip(cells, res):
        p = sc.config.pattern
        if s in seeds:
            rows.append(_record(p, s, m, r))
        if s == config.study_seed:
            entry = study_like.setdefault(p, {"failed_demos": list(sc.failed_demos), "methods": {}})
            entry["methods"][m] = {k: r[k] for k in (*METRICS, "seconds", "error")}
            entry.setdefault("_Y", {})[m] = r["Y"]
    reproductions = {p: study_like[p].pop("_Y") for p in study_like}
    results = {
        "description": "2-D study (sine/cosine) of ringrail.eval.study2d; metrics against the ground truth",
        "config": _config_dict(config, seeds),
        "machine": machine,
        "study_reference_rmse": STUDY_RMSE,
        "study_like": {"seed": config.study_seed, "patterns": study_like},
        "aggregate": _aggregate(rows, ("pattern", "method")),
        "paired": paired_comparison(rows),
        "reference_success_mean": _aggregate(
            [
                _record(p, s, "success_mean", success_mean_metrics(scenarios[(p, s)]))
                for p in config.patterns
                for s in seeds
            ],
            ("pattern", "method"),
        ),
        "per_seed": rows,
    }

    sensitivity = None
    if config.sensitivity:
        sseeds = config.seed_list(config.sensitivity_seeds)
        n_demos = config.scenario_config(config.patterns[0], 0).n_demos
        cells = []
        for p in config.patterns:
            for k in range(1, n_demos + 1):
                for s in sseeds:
                    sc = generate_scenario(config.scenario_config(p, k), random_state=s)
                    cells += [(m, sc, s, kwargs_of[m]) for m in config.methods]
        res = _run_cells(cells, learner_factory, jobs, progress)
        srows = [_record(sc.config.pattern, s, m, r, n_failed=sc.config.n_failed) for (m, sc, s, _), r in zip(cells, res)]
        sensitivity = {
            "description": "sensitivity to the number of failed demos (of n_demos)",
            "config": _config_dict(config, sseeds),
            "machine": machine,
            "aggregate": _aggregate(srows, ("pattern", "n_failed", "method")),
            "per_seed": srows,
        }

    ablation = None
    if config.ablation:
        aseeds = config.seed_list(config.ablation_seeds)
        base = dict(config.learner_kwargs.get("proposed", {}))
        cells, names = [], []
        for p in config.patterns:
            for s in aseeds:
                sc = generate_scenario(config.scenario_config(p, config.n_failed), random_state=s)
                for name, extra in config.ablations.items():
                    cells.append(("proposed", sc, s, {**base, **extra}))
                    names.append(name)
        res = _run_cells(cells, learner_factory, jobs, progress)
        arows = [_record(sc.config.pattern, s, "proposed", r, variant=v) for v, (_, sc, s, _), r in zip(names, cells, res)]
        ablation = {
            "description": "ablation of the proposed cost (eqs. 10-14); kwargs added to the learner's defaults",
            "variants": {k: dict(v) for k, v in config.ablations.items()},
            "config": _config_dict(config, aseeds),
            "machine": machine,
            "aggregate": _aggregate(arows, ("pattern", "variant")),
            "per_seed": arows,
        }

    files: list[str] = []
    if out is not None:
        from ringrail.eval.study2d_report import write_outputs

        files = write_outputs(out, config, results, reproductions, sensitivity, ablation)
    results_out = dict(results)
    results_out["study_like"] = dict(results["study_like"], reproductions=reproductions)
    return {"results": results_out, "sensitivity": sensitivity, "ablation": ablation, "files": files}


def _check_learners(config: StudyConfig, kwargs_of: Mapping[str, dict[str, Any]]) -> None:
    """Build every learner the study will fit once, so that an unknown method or a keyword
    its constructor does not take fails here instead of being recorded as "raised" in
    every cell (``run_method`` turns a fit's ``ValueError`` into a result)."""
    from ringrail.learners import make_learner

    unknown = sorted(set(config.learner_kwargs) - set(config.methods) - ({"proposed"} if config.ablation else set()))
    if unknown:
        raise ValueError(f"learner_kwargs names methods that are not run: {unknown!r}")
    checks = [(m, kwargs_of[m], f"learner_kwargs[{m!r}]") for m in config.methods]
    if config.ablation:
        base = dict(config.learner_kwargs.get("proposed", {}))
        checks += [("proposed", {**base, **extra}, f"ablations[{name!r}]") for name, extra in config.ablations.items()]
    for method, kwargs, where in checks:
        try:
            make_learner(method, random_state=0, **kwargs)  # ValueError names an unknown method
        except TypeError as exc:
            raise ValueError(f"{where} = {kwargs!r} is not accepted by {method!r}: {exc}") from None


def _config_dict(config: StudyConfig, seeds: list[int]) -> dict[str, Any]:
    d = asdict(config)
    d["seed_list"] = seeds
    d["scenario_defaults"] = {p: asdict(config.scenario_config(p, config.n_failed)) for p in config.patterns}
    return d


def machine_info() -> dict[str, Any]:
    """Where the numbers were measured."""
    import numpy
    import scipy
    import sklearn

    import ringrail

    return {
        "ringrail": ringrail.__version__,
        "git_commit": _git_commit(),
        "git_dirty": _git_dirty(),
        "machine": platform.machine(),
        "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
        "scikit-learn": sklearn.__version__,
    }


def _git_commit() -> str | None:
    """Commit of the source tree the package runs from, if it is a git checkout."""
    import subprocess

    try:
        done = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=Path(__file__).parent, capture_output=True, text=True, timeout=10
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() or None if done.returncode == 0 else None


def _git_dirty() -> bool | None:
    """Whether the learners or this module differ from the commit (None if unknown)."""
    import subprocess

    try:
        done = subprocess.run(
            ["git", "status", "--porcelain", "--", "learners", "eval/study2d.py"], cwd=Path(__file__).parent.parent,
            capture_output=True, text=True, timeout=10,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return bool(done.stdout.strip()) if done.returncode == 0 else None


# The tables and figures live in ringrail.eval.study2d_report (which imports this
# module); these names stay reachable from here without an import cycle.
_REPORT_NAMES = ("results_markdown", "sensitivity_markdown", "ablation_markdown", "plot_study",
                 "plot_sensitivity", "write_outputs")


def __getattr__(name: str) -> Any:
    if name in _REPORT_NAMES:
        from ringrail.eval import study2d_report

        return getattr(study2d_report, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
