"""Human-motion imperfection generators for the scripted teleoperator.

Two forms of each process:

* functions (:func:`band_limited_noise`, :func:`ornstein_uhlenbeck`,
  :func:`disturbance_pulses`) return ``n`` steps at once, for analysis and tests;
* streams (:class:`TremorStream`, :class:`OUStream`, :class:`PulseTrain`) are what the
  teleoperator uses: they draw lazily, in chunks of a fixed number of control steps
  (:data:`CHUNK_STEPS`), from a generator of their own, carrying the filter state from one
  chunk to the next. Step ``k`` of a stream therefore depends only on its generator's seed,
  never on how many steps an episode may last (its time limit) or on what the other
  streams drew: a seed means one demonstration whatever the budget.

Filtering is done with :mod:`scipy.signal`.
"""

from __future__ import annotations

import math
import numbers

import numpy as np
from scipy import signal

from ringrail._validation import check_scalar
from ringrail.demos._quat import quat_slerp
from ringrail.errors import InvalidParameterError

__all__ = [
    "band_limited_noise",
    "ornstein_uhlenbeck",
    "disturbance_pulses",
    "hand_response",
    "FirstOrderLag",
    "CHUNK_STEPS",
    "TremorStream",
    "OUStream",
    "PulseTrain",
    "HandResponse",
]

# Tremor is synthesised at a rate of at least this (Hz) and then sampled at the control
# rate: the band (8-12 Hz) must lie well below the synthesis Nyquist frequency even when
# the control loop itself runs slower, exactly as a real console samples the hand.
_MIN_SYNTHESIS_RATE = 200.0
# Seconds of filter warm-up discarded so that the output is stationary from step 0.
_WARMUP = 2.0


def band_limited_noise(
    n: int,
    dt: float,
    rng: np.random.Generator,
    rms: float,
    band: tuple[float, float] = (8.0, 12.0),
    dim: int = 3,
    order: int = 4,
) -> np.ndarray:
    """Gaussian noise band-passed to ``band`` Hz: a model of physiological tremor.

    White noise is synthesised at ``max(1/dt, 200 Hz)`` (an integer multiple of the
    control rate), filtered by a Butterworth band-pass (second-order sections), and
    sampled once per control step. The output is scaled with the filter's exact noise
    gain, so each component has stationary standard deviation ``rms``.

    Args:
        n: Number of control steps.
        dt: Control period, seconds.
        rng: The generator to draw from.
        rms: Stationary standard deviation of each component (any unit); 0 gives zeros.
        band: Pass band (low, high) in Hz, 0 < low < high.
        dim: Number of independent components.
        order: Butterworth order of each band edge.

    Returns:
        Array of shape (n, dim).
    """
    n = check_scalar(n, "n", numbers.Integral, min_val=1)
    dt = check_scalar(dt, "dt", min_val=0, closed="neither")
    rms = check_scalar(rms, "rms", min_val=0)
    low, high = (float(b) for b in band)
    if not 0 < low < high:
        raise InvalidParameterError(f"band must satisfy 0 < low < high (Hz), got {band!r}")
    sub = max(1, math.ceil(_MIN_SYNTHESIS_RATE * dt))
    fs = sub / dt
    if high >= 0.45 * fs:
        raise InvalidParameterError(
            f"band {band!r} is too high for a synthesis rate of {fs:.1f} Hz"
        )
    warm = int(round(_WARMUP * fs))
    # Drawn even for rms = 0, so that switching tremor off leaves every later draw (drift,
    # tilt, speed, pulses) unchanged: an ablation then compares the same realisation.
    white = rng.standard_normal((warm + n * sub, dim))
    if rms == 0:
        return np.zeros((n, dim))
    sos = signal.butter(order, (low, high), btype="bandpass", fs=fs, output="sos")
    filtered = signal.sosfilt(sos, white, axis=0)[warm::sub][:n]
    # Noise gain = sqrt(sum of the squared impulse response); long enough to converge.
    impulse = np.zeros(int(20 * fs / low))
    impulse[0] = 1.0
    gain = math.sqrt(float(np.sum(signal.sosfilt(sos, impulse) ** 2)))
    return filtered * (rms / gain)


def ornstein_uhlenbeck(
    n: int,
    dt: float,
    rng: np.random.Generator,
    sigma: float,
    tau: float,
    dim: int = 3,
    start: str = "zero",
) -> np.ndarray:
    """Ornstein-Uhlenbeck process sampled exactly at the control steps: slow drift.

    ``x[k+1] = a x[k] + sigma sqrt(1 - a^2) xi[k]`` with ``a = exp(-dt / tau)``, i.e. a
    mean-reverting random walk with stationary standard deviation ``sigma`` and
    correlation time ``tau``.

    Args:
        n: Number of control steps.
        dt: Control period, seconds.
        rng: The generator to draw from.
        sigma: Stationary standard deviation (any unit); 0 gives zeros.
        tau: Correlation time, seconds.
        dim: Number of independent components.
        start: "zero" (drift builds up from nothing, e.g. a hand that starts on target)
            or "stationary" (x[0] drawn from the stationary distribution).

    Returns:
        Array of shape (n, dim); row 0 is the initial value.
    """
    n = check_scalar(n, "n", numbers.Integral, min_val=1)
    dt = check_scalar(dt, "dt", min_val=0, closed="neither")
    tau = check_scalar(tau, "tau", min_val=0, closed="neither")
    sigma = check_scalar(sigma, "sigma", min_val=0)
    if start not in ("zero", "stationary"):
        raise InvalidParameterError(f"start must be 'zero' or 'stationary', got {start!r}")
    xi = rng.standard_normal((n, dim))
    if sigma == 0:
        return np.zeros((n, dim))
    a = math.exp(-dt / tau)
    drive = sigma * math.sqrt(1.0 - a * a) * xi
    if start == "zero":
        drive[0] = 0.0
    else:
        drive[0] = sigma * xi[0]
    return signal.lfilter([1.0], [1.0, -a], drive, axis=0)


def disturbance_pulses(
    n: int,
    dt: float,
    rng: np.random.Generator,
    rate: float,
    peak: float,
    duration: float,
    start_after: float = 0.0,
    dim: int = 3,
) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """Half-sine force pulses at Poisson-distributed onsets, in random directions.

    Args:
        n: Number of control steps.
        dt: Control period, seconds.
        rng: The generator to draw from.
        rate: Rate of the Poisson process of onsets, per second, while no pulse is
            running (0 for none). Pulses never overlap: each waiting time starts when the
            previous pulse ends, so the mean number per second is
            ``rate / (1 + rate * duration)``.
        peak: Peak force magnitude of a pulse (N); each pulse's peak is drawn uniformly
            in [0.5, 1] x ``peak``.
        duration: Length of one pulse, seconds.
        start_after: No pulse starts before this time, seconds (the operator settles).
        dim: Dimension of the force (3 for a world-frame force).

    Returns:
        ``(force, pulses)``: force of shape (n, dim), and the list of pulses as half-open
        step ranges ``(start, stop)``.
    """
    n = check_scalar(n, "n", numbers.Integral, min_val=1)
    # The teleoperator's lazy stream, run for n steps: one implementation of the process
    # (it draws onset, direction, peak in the same order a batch loop would).
    train = PulseTrain(dt, rng, rate, peak, duration, start_after=start_after, dim=dim)
    force = np.zeros((n, dim))
    for k in range(n):
        force[k] = train.force(k)
    return force, train.pulses_until(n)


def hand_response(
    force: np.ndarray, dt: float, mass: float, damping: float, stiffness: float
) -> np.ndarray:
    """Displacement of the operator's hand on the master under an external force.

    The hand-arm system holding the master is modelled as a mass-spring-damper
    ``m x'' + c x' + k x = F`` (arm impedance), simulated exactly for piecewise-constant
    force with :func:`scipy.signal.cont2discrete` (zero-order hold).

    Args:
        force: Force on the master, N, shape (n, dim).
        dt: Control period, seconds.
        mass: Effective hand mass, kg.
        damping: Arm damping, N·s/m.
        stiffness: Arm stiffness, N/m.

    Returns:
        Hand displacement in metres, shape (n, dim); row k is the displacement at the end
        of step k.
    """
    force = np.asarray(force, dtype=float)
    if force.ndim != 2:
        raise InvalidParameterError(f"force must have shape (n, dim), got shape {force.shape!r}")
    dt = check_scalar(dt, "dt", min_val=0, closed="neither")
    mass = check_scalar(mass, "mass", min_val=0, closed="neither")
    damping = check_scalar(damping, "damping", min_val=0, closed="neither")
    stiffness = check_scalar(stiffness, "stiffness", min_val=0, closed="neither")
    a = np.array([[0.0, 1.0], [-stiffness / mass, -damping / mass]])
    b = np.array([[0.0], [1.0 / mass]])
    c = np.array([[1.0, 0.0]])
    ad, bd, _, _, _ = signal.cont2discrete((a, b, c, np.zeros((1, 1))), dt, method="zoh")
    state = np.zeros((2, force.shape[1]))
    out = np.empty_like(force)
    for k in range(force.shape[0]):
        state = ad @ state + bd @ force[k : k + 1]
        out[k] = state[0]
    return out


class FirstOrderLag:
    """First-order low-pass filter of a pose: the neuromuscular lag of the operator's hand.

    Position follows ``y += alpha (x - y)`` and orientation is slerped by the same
    fraction, with ``alpha = 1 - exp(-dt / tau)`` (exact for a step held over ``dt``).
    A ``tau`` of 0 passes the input through.

    Args:
        tau: Time constant, seconds (>= 0).
        dt: Control period, seconds.
    """

    def __init__(self, tau: float, dt: float) -> None:
        tau = check_scalar(tau, "tau", min_val=0)
        dt = check_scalar(dt, "dt", min_val=0, closed="neither")
        self.alpha = 1.0 if tau == 0 else 1.0 - math.exp(-dt / tau)
        self.state: np.ndarray | None = None

    def reset(self, pose: np.ndarray) -> None:
        """Start the filter at ``pose`` (shape (7,))."""
        self.state = np.array(pose, dtype=float)

    def __call__(self, pose: np.ndarray) -> np.ndarray:
        """Advance one step towards ``pose`` (shape (7,)); returns the filtered pose (7,)."""
        if self.state is None:
            self.reset(pose)
            return self.state.copy()
        a = self.alpha
        y = self.state
        y[:3] += a * (pose[:3] - y[:3])
        y[3:] = quat_slerp(y[3:], pose[3:], a)
        return y.copy()


# Control steps drawn at a time by the streams. Fixed, so that step k of a stream is the
# same number whatever the episode's length; a constant of the data format, not a knob
# (changing it changes every demonstration).
CHUNK_STEPS = 256


class _ChunkedStream:
    """Rows of a process, shape (dim,) per control step, drawn lazily in fixed chunks."""

    def __init__(self, dim: int) -> None:
        self.dim = int(dim)
        self._chunks: list[np.ndarray] = []

    def _next_chunk(self) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def __getitem__(self, k: int) -> np.ndarray:
        """Row ``k`` (k >= 0) of the process, shape (dim,)."""
        if k < 0:
            raise IndexError(f"stream steps start at 0, got {k!r}")
        c, r = divmod(int(k), CHUNK_STEPS)
        while len(self._chunks) <= c:
            self._chunks.append(self._next_chunk())
        return self._chunks[c][r]


class TremorStream(_ChunkedStream):
    """Band-limited Gaussian noise (tremor) as :func:`band_limited_noise`, drawn lazily.

    The Butterworth filter runs at the synthesis rate over consecutive chunks with its
    state carried over, after the same warm-up, so the rows are stationary from step 0.

    Args:
        dt: Control period, seconds.
        rng: This stream's own generator.
        rms: Stationary standard deviation of each component; 0 gives zeros (no draws).
        band: Pass band (low, high), Hz.
        dim: Number of components.
        order: Butterworth order of each band edge.
    """

    def __init__(
        self,
        dt: float,
        rng: np.random.Generator,
        rms: float,
        band: tuple[float, float] = (8.0, 12.0),
        dim: int = 3,
        order: int = 4,
    ) -> None:
        super().__init__(dim)
        dt = check_scalar(dt, "dt", min_val=0, closed="neither")
        rms = check_scalar(rms, "rms", min_val=0)
        low, high = (float(b) for b in band)
        if not 0 < low < high:
            raise InvalidParameterError(f"band must satisfy 0 < low < high (Hz), got {band!r}")
        self._sub = max(1, math.ceil(_MIN_SYNTHESIS_RATE * dt))
        fs = self._sub / dt
        if high >= 0.45 * fs:
            raise InvalidParameterError(
                f"band {band!r} is too high for a synthesis rate of {fs:.1f} Hz"
            )
        self._rng = rng
        self._rms = float(rms)
        if self._rms == 0:
            return
        self._sos = signal.butter(order, (low, high), btype="bandpass", fs=fs, output="sos")
        impulse = np.zeros(int(20 * fs / low))
        impulse[0] = 1.0
        gain = math.sqrt(float(np.sum(signal.sosfilt(self._sos, impulse) ** 2)))
        self._scale = self._rms / gain
        zi = np.zeros((self._sos.shape[0], 2, dim))
        _, self._zi = signal.sosfilt(
            self._sos, rng.standard_normal((int(round(_WARMUP * fs)), dim)), axis=0, zi=zi
        )

    def _next_chunk(self) -> np.ndarray:
        if self._rms == 0:
            return np.zeros((CHUNK_STEPS, self.dim))
        white = self._rng.standard_normal((CHUNK_STEPS * self._sub, self.dim))
        out, self._zi = signal.sosfilt(self._sos, white, axis=0, zi=self._zi)
        return out[:: self._sub] * self._scale


class OUStream(_ChunkedStream):
    """Ornstein-Uhlenbeck process as :func:`ornstein_uhlenbeck`, drawn lazily.

    Args:
        dt: Control period, seconds.
        rng: This stream's own generator.
        sigma: Stationary standard deviation; 0 gives zeros (no draws).
        tau: Correlation time, seconds.
        dim: Number of components.
        start: "zero" (row 0 is 0) or "stationary" (row 0 from the stationary law).
    """

    def __init__(
        self,
        dt: float,
        rng: np.random.Generator,
        sigma: float,
        tau: float,
        dim: int = 3,
        start: str = "zero",
    ) -> None:
        super().__init__(dim)
        dt = check_scalar(dt, "dt", min_val=0, closed="neither")
        tau = check_scalar(tau, "tau", min_val=0, closed="neither")
        sigma = check_scalar(sigma, "sigma", min_val=0)
        if start not in ("zero", "stationary"):
            raise InvalidParameterError(f"start must be 'zero' or 'stationary', got {start!r}")
        self._rng = rng
        self._sigma = float(sigma)
        self._a = math.exp(-dt / tau)
        self._start = start
        self._last: np.ndarray | None = None

    def _next_chunk(self) -> np.ndarray:
        if self._sigma == 0:
            return np.zeros((CHUNK_STEPS, self.dim))
        a = self._a
        xi = self._rng.standard_normal((CHUNK_STEPS, self.dim))
        drive = self._sigma * math.sqrt(1.0 - a * a) * xi
        if self._last is None:
            drive[0] = 0.0 if self._start == "zero" else self._sigma * xi[0]
            zi = np.zeros((1, self.dim))
        else:
            zi = (a * self._last)[None, :]  # lfilter's state: y[0] = drive[0] + a * y[-1]
        out, _ = signal.lfilter([1.0], [1.0, -a], drive, axis=0, zi=zi)
        self._last = out[-1].copy()
        return out


class PulseTrain:
    """Half-sine force pulses at Poisson onsets, as :func:`disturbance_pulses`, drawn lazily.

    Onsets are drawn one at a time, only once the episode reaches the previous pulse's end,
    so the pulses of a short episode are a prefix of those of a long one, and
    :meth:`pulses_until` lists only what happened within the steps taken.

    Args:
        dt: Control period, seconds.
        rng: This stream's own generator.
        rate: Onset rate per second while no pulse runs (0 for none).
        peak: Peak force (N); each pulse's peak is uniform in [0.5, 1] x ``peak``.
        duration: Pulse length, seconds.
        start_after: No pulse starts before this time, seconds.
        dim: Dimension of the force.
    """

    def __init__(
        self,
        dt: float,
        rng: np.random.Generator,
        rate: float,
        peak: float,
        duration: float,
        start_after: float = 0.0,
        dim: int = 3,
    ) -> None:
        self.dt = check_scalar(dt, "dt", min_val=0, closed="neither")
        duration = check_scalar(duration, "duration", min_val=0, closed="neither")
        rate = check_scalar(rate, "rate", min_val=0)
        peak = check_scalar(peak, "peak", min_val=0)
        self._rng = rng
        self._rate = float(rate)
        self._peak = float(peak)
        self._duration = duration
        self._width = max(1, int(round(duration / self.dt)))
        self._shape = np.sin(np.pi * (np.arange(self._width) + 0.5) / self._width)
        self.dim = int(dim)
        self._active = self._rate > 0 and self._peak > 0
        self._t = float(start_after)  # end of the last pulse, s (waiting starts here)
        # Drawn pulses: (start step, stop step, force vector at the peak).
        self._pulses: list[tuple[int, int, np.ndarray]] = []
        self._next_onset: int | None = None
        self._draw_onset()

    def _draw_onset(self) -> None:
        if not self._active:
            return
        self._t += self._rng.exponential(1.0 / self._rate)
        self._next_onset = int(self._t / self.dt)

    def force(self, k: int) -> np.ndarray:
        """Force during step ``k``, shape (dim,); steps must be asked in increasing order."""
        while self._next_onset is not None and self._next_onset <= k:
            direction = self._rng.standard_normal(self.dim)
            direction /= np.linalg.norm(direction)
            vec = self._peak * self._rng.uniform(0.5, 1.0) * direction
            k0 = self._next_onset
            self._pulses.append((k0, k0 + self._width, vec))
            self._t += self._duration
            self._draw_onset()
        out = np.zeros(self.dim)
        for k0, k1, vec in reversed(self._pulses):
            if k1 <= k:
                break
            if k0 <= k:
                out += self._shape[k - k0] * vec
        return out

    def pulses_until(self, n_steps: int) -> list[tuple[int, int]]:
        """Pulses that started within the first ``n_steps`` steps, as half-open step ranges
        ``(start, stop)`` with ``stop`` clipped to ``n_steps``."""
        return [(k0, min(k1, n_steps)) for k0, k1, _ in self._pulses if k0 < n_steps]


class HandResponse:
    """The hand-arm's displacement under a force, one step at a time, as :func:`hand_response`.

    Args:
        dt: Control period, seconds.
        mass, damping, stiffness: The mass-spring-damper, kg, N·s/m, N/m.
        dim: Dimension of the force.
    """

    def __init__(
        self, dt: float, mass: float, damping: float, stiffness: float, dim: int = 3
    ) -> None:
        dt = check_scalar(dt, "dt", min_val=0, closed="neither")
        mass = check_scalar(mass, "mass", min_val=0, closed="neither")
        damping = check_scalar(damping, "damping", min_val=0, closed="neither")
        stiffness = check_scalar(stiffness, "stiffness", min_val=0, closed="neither")
        a = np.array([[0.0, 1.0], [-stiffness / mass, -damping / mass]])
        b = np.array([[0.0], [1.0 / mass]])
        c = np.array([[1.0, 0.0]])
        self._ad, self._bd, _, _, _ = signal.cont2discrete(
            (a, b, c, np.zeros((1, 1))), dt, method="zoh"
        )
        self._state = np.zeros((2, dim))

    def __call__(self, force: np.ndarray) -> np.ndarray:
        """Advance one step under ``force`` (dim,); returns the displacement (dim,), m."""
        self._state = self._ad @ self._state + self._bd @ np.asarray(force, float)[None, :]
        return self._state[0].copy()
