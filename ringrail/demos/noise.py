"""Human-motion imperfection generators for the scripted teleoperator.

Each function draws from the ``numpy.random.Generator`` it is given (the teleoperator's
one generator) and returns a whole episode's worth of samples at once, so that the
closed control loop only indexes arrays. Filtering is done with :mod:`scipy.signal`.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import signal

from ringrail.demos._quat import quat_slerp

__all__ = [
    "band_limited_noise",
    "ornstein_uhlenbeck",
    "disturbance_pulses",
    "hand_response",
    "FirstOrderLag",
]

# Tremor is synthesised at a rate of at least this (Hz) and then sampled at the control
# rate: the band (8-12 Hz) must lie well below the synthesis Nyquist frequency even when
# the control loop itself runs slower, exactly as a real console samples the hand.
_MIN_SYNTHESIS_RATE = 200.0
# Seconds of filter warm-up discarded so that the output is stationary from step 0.
_WARMUP = 2.0


def _check_positive(value: float, name: str) -> float:
    if not (isinstance(value, (int, float, np.floating, np.integer)) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return float(value)


def _check_steps(n: int) -> int:
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    return int(n)


def band_limited_noise(n: int, dt: float, rng: np.random.Generator, rms: float,
                       band: tuple[float, float] = (8.0, 12.0), dim: int = 3, order: int = 4) -> np.ndarray:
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
    n = _check_steps(n)
    dt = _check_positive(dt, "dt")
    if not (math.isfinite(rms) and rms >= 0):
        raise ValueError(f"rms must be a non-negative finite number, got {rms!r}")
    low, high = (float(b) for b in band)
    if not 0 < low < high:
        raise ValueError(f"band must satisfy 0 < low < high (Hz), got {band!r}")
    sub = max(1, math.ceil(_MIN_SYNTHESIS_RATE * dt))
    fs = sub / dt
    if high >= 0.45 * fs:
        raise ValueError(f"band {band!r} is too high for a synthesis rate of {fs:.1f} Hz")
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


def ornstein_uhlenbeck(n: int, dt: float, rng: np.random.Generator, sigma: float, tau: float,
                       dim: int = 3, start: str = "zero") -> np.ndarray:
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
    n = _check_steps(n)
    dt = _check_positive(dt, "dt")
    tau = _check_positive(tau, "tau")
    if not (math.isfinite(sigma) and sigma >= 0):
        raise ValueError(f"sigma must be a non-negative finite number, got {sigma!r}")
    if start not in ("zero", "stationary"):
        raise ValueError(f"start must be 'zero' or 'stationary', got {start!r}")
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


def disturbance_pulses(n: int, dt: float, rng: np.random.Generator, rate: float, peak: float,
                       duration: float, start_after: float = 0.0, dim: int = 3,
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
    n = _check_steps(n)
    dt = _check_positive(dt, "dt")
    duration = _check_positive(duration, "duration")
    if not (math.isfinite(rate) and rate >= 0):
        raise ValueError(f"rate must be a non-negative finite number, got {rate!r}")
    if not (math.isfinite(peak) and peak >= 0):
        raise ValueError(f"peak must be a non-negative finite number, got {peak!r}")
    force = np.zeros((n, dim))
    pulses: list[tuple[int, int]] = []
    if rate == 0 or peak == 0:
        return force, pulses
    horizon = n * dt
    t = float(start_after)
    width = max(1, int(round(duration / dt)))
    shape = np.sin(np.pi * (np.arange(width) + 0.5) / width)
    while True:
        t += rng.exponential(1.0 / rate)
        if t >= horizon:
            break
        direction = rng.standard_normal(dim)
        direction /= np.linalg.norm(direction)
        magnitude = peak * rng.uniform(0.5, 1.0)
        k0 = int(t / dt)
        k1 = min(n, k0 + width)
        force[k0:k1] += magnitude * shape[: k1 - k0, None] * direction[None, :]
        pulses.append((k0, k1))
        t += duration  # pulses do not overlap: the next one is drawn after this ends
    return force, pulses


def hand_response(force: np.ndarray, dt: float, mass: float, damping: float, stiffness: float) -> np.ndarray:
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
        raise ValueError(f"force must have shape (n, dim), got shape {force.shape!r}")
    dt = _check_positive(dt, "dt")
    mass = _check_positive(mass, "mass")
    damping = _check_positive(damping, "damping")
    stiffness = _check_positive(stiffness, "stiffness")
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
        if not (math.isfinite(tau) and tau >= 0):
            raise ValueError(f"tau must be a non-negative finite number, got {tau!r}")
        dt = _check_positive(dt, "dt")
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
