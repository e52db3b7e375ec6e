"""Statistics of the imperfection generators against their analytic definitions."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy import signal

from ringrail.demos import noise


def test_tremor_band_and_rms():
    dt = 0.01
    x = noise.band_limited_noise(20000, dt, np.random.default_rng(0), rms=1e-3, dim=2)
    assert x.shape == (20000, 2)
    np.testing.assert_allclose(x.std(axis=0), 1e-3, rtol=0.08)
    f, pxx = signal.welch(x[:, 0], fs=1 / dt, nperseg=1024)
    in_band = pxx[(f >= 8) & (f <= 12)].sum()
    assert in_band / pxx.sum() > 0.75
    # Nothing slow: the drift band is empty.
    assert pxx[f < 4].sum() / pxx.sum() < 0.02


def test_tremor_when_control_rate_is_slow():
    # 20 Hz control (Nyquist 10 Hz): synthesised at >= 200 Hz then sampled; still unit RMS.
    x = noise.band_limited_noise(20000, 0.05, np.random.default_rng(1), rms=2.0, dim=1)
    assert x.std() == pytest.approx(2.0, rel=0.08)


def test_tremor_zero_and_bad_args():
    assert not noise.band_limited_noise(10, 0.01, np.random.default_rng(0), rms=0).any()
    with pytest.raises(ValueError, match="band"):
        noise.band_limited_noise(10, 0.01, np.random.default_rng(0), 1.0, band=(12, 8))
    with pytest.raises(ValueError, match=r"dt must be a finite number in the range \(0"):
        noise.band_limited_noise(10, 0.0, np.random.default_rng(0), 1.0)


def test_ou_stationary_std_and_correlation():
    dt, tau, sigma = 0.02, 0.5, 0.3
    x = noise.ornstein_uhlenbeck(
        200000, dt, np.random.default_rng(2), sigma, tau, dim=1, start="stationary"
    )[:, 0]
    assert x.std() == pytest.approx(sigma, rel=0.05)
    lag = int(tau / dt)
    rho = np.corrcoef(x[:-lag], x[lag:])[0, 1]
    assert rho == pytest.approx(np.exp(-1), abs=0.03)
    z = noise.ornstein_uhlenbeck(5, dt, np.random.default_rng(2), sigma, tau, start="zero")
    assert np.all(z[0] == 0)


def test_pulses_rate_shape_and_spacing():
    dt = 0.02
    f, pulses = noise.disturbance_pulses(
        50000, dt, np.random.default_rng(3), rate=0.5, peak=4.0, duration=0.3, start_after=1.0
    )
    horizon = 50000 * dt
    # Poisson count with mean ~ rate * (horizon - dead time); generous 5-sigma bounds.
    expected = 0.5 * horizon / (1 + 0.5 * 0.3)
    assert abs(len(pulses) - expected) < 5 * np.sqrt(expected)
    assert pulses[0][0] >= int(1.0 / dt)
    assert all(b[0] >= a[1] for a, b in itertools.pairwise(pulses))
    mags = np.linalg.norm(f, axis=1)
    assert mags.max() <= 4.0 + 1e-12
    outside = np.ones(len(f), bool)
    for a, b in pulses:
        outside[a:b] = False
    assert not f[outside].any()


def test_hand_response_static_deflection():
    dt = 0.01
    force = np.zeros((600, 3))
    force[:, 1] = 2.0
    x = noise.hand_response(force, dt, mass=1.0, damping=20.0, stiffness=200.0)
    # A constant force settles at F / k.
    np.testing.assert_allclose(x[-1], [0.0, 0.01, 0.0], atol=1e-6)
    # The impulse response decays back to zero after a pulse.
    pulse = np.zeros((600, 1))
    pulse[:30] = 5.0
    y = noise.hand_response(pulse, dt, 1.0, 20.0, 200.0)
    assert abs(y[-1, 0]) < 1e-6 and y.max() > 0


def test_first_order_lag_step_response():
    dt, tau = 0.01, 0.2
    lag = noise.FirstOrderLag(tau, dt)
    start = np.array([0, 0, 0, 1, 0, 0, 0.0])
    target = np.array([1, 0, 0, np.cos(0.5), np.sin(0.5), 0, 0])
    lag.reset(start)
    n = int(tau / dt)
    for _ in range(n):
        y = lag(target)
    # After one time constant: 1 - e^-1 of the way, in position and in rotation angle.
    assert y[0] == pytest.approx(1 - np.exp(-1), rel=1e-9)
    angle = 2 * np.arctan2(y[4], y[3])
    assert angle == pytest.approx(1.0 * (1 - np.exp(-1)), rel=1e-9)
    assert np.linalg.norm(y[3:]) == pytest.approx(1.0)
