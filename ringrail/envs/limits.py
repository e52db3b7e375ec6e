"""The PSM's joint limits, read from the MJCF, and a speed-limited joint reference.

Every limit is written once, in ``ringrail/assets/psm.xml``: position ranges on the
joints (the servos inherit them as their control range) and the dVRK's joint velocity
and acceleration limits as the custom numerics ``psm_velocity_limit`` and
``psm_acceleration_limit``. Everything else reads them from a compiled model.

:func:`advance_reference` moves the servos' reference towards a joint target within
those limits, so that no command, however far, can fling the ring through the wire
between two physics substeps.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ringrail.errors import SceneError

ARM_JOINTS = ("psm_yaw", "psm_pitch", "psm_insert", "psm_roll", "psm_wrist_pitch", "psm_wrist_yaw")


@dataclass(frozen=True)
class JointLimits:
    """Limits of the six arm joints (yaw, pitch, insertion, roll, wrist pitch, wrist yaw).

    Attributes:
        lower, upper: position range, shape (6,), rad (m for insertion).
        velocity: speed limit, shape (6,), rad/s (m/s).
        acceleration: acceleration limit, shape (6,), rad/s^2 (m/s^2).
    """

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> JointLimits:
        """Read the limits of a model that contains ``psm.xml``.

        Raises:
            SceneError: a joint or one of the two numerics is missing.
        """
        try:
            ids = [model.joint(name).id for name in ARM_JOINTS]
            vel = np.array(model.numeric("psm_velocity_limit").data, dtype=float)
            acc = np.array(model.numeric("psm_acceleration_limit").data, dtype=float)
        except KeyError as exc:
            raise SceneError(f"the model lacks a PSM joint or speed limit: {exc}") from None
        if vel.shape != (6,) or acc.shape != (6,) or (vel <= 0).any() or (acc <= 0).any():
            raise SceneError(f"PSM speed limits must be 6 positive numbers, got {vel!r} and {acc!r}")
        rng = np.array(model.jnt_range[ids], dtype=float)
        for arr in (rng, vel, acc):
            arr.flags.writeable = False
        return cls(lower=rng[:, 0], upper=rng[:, 1], velocity=vel, acceleration=acc)


def advance_reference(q_ref: np.ndarray, v_ref: np.ndarray, target: np.ndarray,
                      target_velocity: np.ndarray, dt: float,
                      limits: JointLimits) -> tuple[np.ndarray, np.ndarray]:
    """One control period of a speed-limited approach to a (moving) joint target.

    The reference moves at a constant velocity ``v`` during the period (the servos'
    position references are interpolated linearly across the physics substeps and ``v``
    is their velocity feed-forward). ``v`` is the velocity that lands on the target at
    the end of the period, unless that needs more than the limits allow: ``v`` differs
    from the previous period's by at most ``acceleration * dt`` and never exceeds
    ``velocity``, and relative to a target moving at ``target_velocity`` it is at most
    the speed from which braking at the acceleration limit still stops on the target,
    so a far target is approached time-optimally without overshoot and a moving one is
    tracked without lag.

    Args:
        q_ref: reference at the start of the period, shape (6,).
        v_ref: reference velocity of the previous period, shape (6,).
        target: joint target for the end of the period, shape (6,), within the position
            limits.
        target_velocity: the target's own velocity (e.g. its change since the last
            period over dt), shape (6,).
        dt: control period, seconds.
        limits: the joint limits.

    Returns:
        ``(q_next, v)``: the reference at the end of the period and its velocity during
        it, shape (6,) each.
    """
    a, vmax = limits.acceleration, limits.velocity
    vt = np.minimum(np.maximum(target_velocity, -vmax), vmax)
    # Where the reference would fall short of the target moving along with it.
    rel = target - q_ref - vt * dt
    dist = np.abs(rel)
    # Land on the target this period if the next one can stop there (dist <= a dt^2),
    # else close at the braking speed.
    closing = np.where(dist <= a * dt * dt, dist / dt, np.minimum(_braking_speed(dist, a, dt), dist / dt))
    v = vt + np.copysign(closing, rel)
    # Never so fast towards a joint limit that braking could not stop short of it.
    v = np.minimum(np.maximum(v, -_braking_speed(q_ref - limits.lower, a, dt)),
                   _braking_speed(limits.upper - q_ref, a, dt))
    step = a * dt
    v = np.minimum(np.maximum(v, v_ref - step), v_ref + step)
    v = np.minimum(np.maximum(v, -vmax), vmax)
    q_next = np.minimum(np.maximum(q_ref + v * dt, limits.lower), limits.upper)
    return q_next, (q_next - q_ref) / dt


def _braking_speed(dist: np.ndarray, a: np.ndarray, dt: float) -> np.ndarray:
    """The largest speed u from which the reference can still stop within ``dist``.

    Moving at u for one period and then slowing by ``a * dt`` per period covers at most
    ``u^2 / (2a) + u dt / 2 + a dt^2 / 8``, so u = sqrt(2 a dist) - a dt / 2; and the
    bound is consistent from one period to the next: after a period at u it allows
    exactly u - a dt, which the acceleration limit can reach.
    """
    return np.maximum(np.sqrt(2.0 * a * np.maximum(dist, 0.0)) - 0.5 * a * dt, 0.0)
