"""The PSM's joint limits, read from the MJCF, and a speed-limited joint reference.

Every limit is written once, in ``ringrail/assets/psm.xml``: position ranges on the
joints (the servos inherit them as their control range) and the dVRK's joint velocity
and acceleration limits as the custom numerics ``psm_velocity_limit`` and
``psm_acceleration_limit``. Everything else reads them from a compiled model.

:class:`ReferenceLimiter` moves the servos' reference towards a joint target within
those limits, so that no command, however far, can fling the ring through the wire
between two physics substeps.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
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
            raise SceneError(
                f"PSM speed limits must be 6 positive numbers, got {vel!r} and {acc!r}"
            )
        rng = np.array(model.jnt_range[ids], dtype=float)
        for arr in (rng, vel, acc):
            arr.flags.writeable = False
        return cls(lower=rng[:, 0], upper=rng[:, 1], velocity=vel, acceleration=acc)


class ReferenceLimiter:
    """Moves the servos' joint reference towards a (moving) target within the limits.

    Each control period the reference moves at a constant velocity ``v`` (the servos'
    position references are interpolated linearly across the physics substeps and ``v``
    is their velocity feed-forward). ``v`` is the velocity that lands on the target at
    the end of the period, unless that needs more than the limits allow: ``v`` differs
    from the previous period's by at most ``acceleration * dt``, never exceeds
    ``velocity``, is never so fast towards a joint limit that braking could not stop
    short of it, and relative to a target moving at its own velocity it is at most the
    speed from which braking still stops on the target — so a far target is approached
    time-optimally without overshoot and a target moving within the limits is tracked
    without lag.

    Scalar Python per joint on plain lists: for six joints it is ~5x faster than numpy's
    small-array calls, and this runs every control step.

    Args:
        limits: the joint limits.
        dt: control period, seconds.
    """

    def __init__(self, limits: JointLimits, dt: float) -> None:
        self.limits = limits
        self.dt = float(dt)
        a = limits.acceleration
        self._rows = [
            tuple(float(x) for x in row)
            for row in zip(
                limits.lower,
                limits.upper,
                limits.velocity,
                a * dt,
                a * dt * dt,
                0.5 * a * dt,
                2.0 * a,
                # Farther than this from a limit its braking bound exceeds the speed limit,
                # so it cannot change v (the speed clamp below gives the same value); the
                # 1e-9 keeps rounding on the safe side.
                (limits.velocity + 0.5 * a * dt) ** 2 / (2.0 * a) * (1.0 + 1e-9),
            )
        ]

    def advance(
        self,
        q_ref: Sequence[float],
        v_ref: Sequence[float],
        target: Sequence[float],
        last_target: Sequence[float],
    ) -> tuple[list[float], list[float]]:
        """One control period.

        Args:
            q_ref: reference at the start of the period, 6 numbers.
            v_ref: reference velocity of the previous period, 6 numbers.
            target: joint target for the end of the period, 6 numbers within the
                position limits.
            last_target: the previous period's target, 6 numbers: the target's own
                velocity is its change over dt.

        Returns:
            ``(q_next, v)``: the reference at the end of the period and its velocity
            during it, lists of 6 floats.
        """
        # min()/max() spelled as conditional expressions (same values, ties included:
        # ``b if b < a else a`` is min(a, b)): builtin calls cost ~3x more, 6 joints x 10.
        dt = self.dt
        q_next, v_next = [0.0] * 6, [0.0] * 6
        for i, ((lo, hi, vmax, a_dt, a_dt2, half, two_a, free), q, vp, goal, last) in enumerate(
            zip(self._rows, q_ref, v_ref, target, last_target)
        ):
            vt = (goal - last) / dt
            vt = -vmax if -vmax > vt else vt
            vt = vmax if vmax < vt else vt
            rel = goal - q - vt * dt  # how far short of the target moving along with it
            dist = abs(rel)
            # Land on the target this period if the next can stop there (dist <= a dt^2),
            # else close at the braking speed.
            closing = dist / dt
            if dist > a_dt2:
                brake = math.sqrt(two_a * dist) - half
                brake = 0.0 if brake < 0.0 else brake
                closing = closing if closing < brake else brake
            v = vt + closing if rel >= 0.0 else vt - closing
            room = hi - q  # never so fast towards a limit that braking could not stop
            if room < free:
                brake = math.sqrt(two_a * (0.0 if room < 0.0 else room)) - half
                brake = 0.0 if brake < 0.0 else brake
                v = brake if brake < v else v
            room = q - lo
            if room < free:
                brake = math.sqrt(two_a * (0.0 if room < 0.0 else room)) - half
                brake = -(0.0 if brake < 0.0 else brake)
                v = brake if brake > v else v
            bound = vp - a_dt  # the acceleration limit, then the speed limit
            v = bound if bound > v else v
            bound = vp + a_dt
            v = bound if bound < v else v
            v = vmax if vmax < v else v
            v = -vmax if -vmax > v else v
            x = q + v * dt
            x = lo if lo > x else x
            x = hi if hi < x else x
            q_next[i], v_next[i] = x, (x - q) / dt
        return q_next, v_next


# Braking speed used above: moving at u for one period and then slowing by a dt per
# period covers at most u^2 / (2a) + u dt / 2 + a dt^2 / 8, so the largest u that stops
# within d is sqrt(2 a d) - a dt / 2; the bound is consistent from one period to the
# next (after a period at u it allows exactly u - a dt, which the acceleration limit can
# reach), so the reference never overshoots a still target or a joint limit.
