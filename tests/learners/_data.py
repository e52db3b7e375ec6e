"""Small synthetic demonstration sets shared by the learner tests."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
from scipy.spatial.transform import Rotation


def wave_demos(rng, n_succ=3, n_fail=2, T=60, Q=2, vary_length=True):
    """Demos of a smooth curve in R^Q; failed ones carry a labelled bump."""
    X, L = [], []
    for i in range(n_succ + n_fail):
        Ti = T + (int(rng.integers(-5, 6)) if vary_length else 0)
        s = np.linspace(0.0, 1.0, Ti)
        y = np.stack(
            [np.sin(2 * np.pi * s + q) for q in range(Q)], axis=1
        ) + 0.01 * rng.standard_normal((Ti, Q))
        lab = np.zeros(Ti, dtype=bool)
        if i >= n_succ:
            bump = 0.5 * np.exp(-0.5 * ((s - 0.4) / 0.05) ** 2)
            y = y + bump[:, None]
            lab = bump > 0.2
        X.append(y)
        L.append(lab)
    return X, L


def pose_demos(rng, n_succ=2, n_fail=1, T=50):
    """Duck-typed demonstrations (t, pose, contact) along a gently turning path."""
    demos = []
    for i in range(n_succ + n_fail):
        Ti = T + int(rng.integers(-4, 5))
        s = np.linspace(0.0, 1.0, Ti)
        pos = np.stack([0.05 * s, 0.02 * np.sin(np.pi * s), 0.005 * s], axis=1)
        pos = pos + 1e-4 * rng.standard_normal((Ti, 3))
        yaw = 0.8 * s + 0.02 * rng.standard_normal(Ti)
        q = Rotation.from_euler("zyx", np.stack([yaw, 0.1 * s, 0 * s], axis=1)).as_quat(
            scalar_first=True
        )
        q[::3] *= -1.0  # the q / -q ambiguity must not matter
        contact = np.zeros(Ti, dtype=bool)
        if i >= n_succ:
            pos[:, 1] += 0.004 * np.exp(-0.5 * ((s - 0.5) / 0.05) ** 2)
            contact = np.abs(s - 0.5) < 0.06
        demos.append(
            SimpleNamespace(t=0.02 * np.arange(Ti), pose=np.hstack([pos, q]), contact=contact)
        )
    return demos
