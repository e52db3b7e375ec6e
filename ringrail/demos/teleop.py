"""A scripted model of a person teleoperating the PSM through the master console.

The model, per control step ``k`` (period ``dt``)::

    s_plan  += v_k dt                       intended progress along the wire
    v_k      = speed * m_k / (1 + curvature_slowdown * kappa(s_plan))
    aim      = threaded_pose(s_plan + v_k * lookahead)       look-ahead on the centreline
    fb      += feedback_gain dt * e_perp(ring seen reaction_delay ago)   visual correction
    desired  = aim (+ fb + drift_k in position, (x) exp(tilt_k) in orientation)
    hand     = first-order lag (lag_tau) of desired          neuromuscular lag
    action   = hand (+ tremor_k + motion_scale * hand_displacement_k)

``m_k`` is a slow log-normal speed modulation, ``kappa`` the rail's curvature, ``e_perp``
the cross-track error of the ring from the centreline as the operator sees it, ``drift``
and ``tilt`` Ornstein-Uhlenbeck processes (tilt is a rotation vector in the ring frame,
i.e. the ring's orientation error relative to the wire tangent), ``tremor`` 8-12 Hz
band-limited noise, and ``hand_displacement`` the response of the operator's arm
(mass-spring-damper) to force pulses on the master.

Why failures happen where the task is hard: a first-order lag of time constant ``tau``
following a point that moves at speed ``v`` round a bend of curvature ``kappa`` cuts the
corner by about ``kappa (v tau)^2 / 2`` and, if not anticipated, tilts the ring by about
``atan(v kappa (tau - lookahead))``. Both grow with curvature and speed; on straight
stretches they vanish. Careful operators (``expert``) slow down in bends and anticipate;
the ``novice`` does neither, and corrects what it sees late (longer reaction delay).

Disturbances are applied at command level by default (``disturbance_target="command"``):
the study perturbed the operator's hand on the master (MTM), upstream of the PSM, so the
perturbation reaches the PSM as a displaced pose command, scaled by the master-slave
motion scale, and is then resisted by the PSM's own position control. With
``disturbance_target="instrument"`` the same pulses are applied as an external force on
the instrument through ``env.unwrapped.set_external_wrench`` instead (a knock on the tool).

The teleoperator acts through the environment's ``"pose"`` action mode: each action is an
absolute target ring-centre pose (x y z qw qx qy qz), which is what a console command is.
In ``"delta"`` mode the same command is expressed as the env's normalised change of its
current target pose (clipped to [-1, 1], so changes beyond ``max_delta_pos`` /
``max_delta_rot`` per step are saturated), for datasets whose actions a policy in the
default action mode can imitate.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Mapping
from typing import Any

import numpy as np

from ringrail._validation import check_random_state, check_scalar
from ringrail.demos import noise
from ringrail.demos._quat import quat_conj, quat_from_rotvec, quat_mul, quat_to_rotvec
from ringrail.demos.presets import OPERATOR_PRESETS, TeleopParams
from ringrail.errors import InvalidParameterError, OperatorStateError

__all__ = ["TeleopParams", "OPERATOR_PRESETS", "ScriptedTeleoperator"]

# Spacing (m) of the centreline table used for the operator's local nearest-point search;
# sub-millimetre so the cross-track error it yields is exact to well below the noise.
_TABLE_STEP = 2.5e-4
# Half-width (m) of the window searched around the intended progress, so that a rail that
# comes back close to itself is never confused with its other branch.
_SEARCH_BEHIND = 0.03
_SEARCH_AHEAD = 0.01
# The operator's noise streams, each with its own generator spawned in this order (append
# new streams at the end: existing ones then keep their draws).
_STREAMS = ("tremor_pos", "tremor_rot", "drift", "tilt", "tilt_bias", "speed", "pulses", "lapses")


class ScriptedTeleoperator:
    """A noisy human operator driving the PSM along the rail (``"pose"`` or ``"delta"`` actions).

    Use :meth:`reset` at the start of every episode (after ``env.reset``), then
    :meth:`act` once per step with the latest ``info`` dict. All randomness comes from one
    generator: ``random_state`` at construction, or the one passed to :meth:`reset`.

    Args:
        params: The model's parameters (default :class:`TeleopParams()`).
        random_state: None, an int seed, or a ``numpy.random.Generator``.
        name: Label stored in dataset metadata (a preset's name, or "custom").
        **overrides: Replace individual fields of ``params``.

    Raises:
        ValueError: on invalid parameters or random_state.
    """

    def __init__(
        self,
        params: TeleopParams | None = None,
        *,
        random_state: Any = None,
        name: str = "custom",
        **overrides: Any,
    ) -> None:
        if params is None:
            params = TeleopParams()
        if not isinstance(params, TeleopParams):
            raise InvalidParameterError(f"params must be a TeleopParams, got {params!r}")
        if overrides:
            known = {f.name for f in dataclasses.fields(TeleopParams)}
            unknown = sorted(set(overrides) - known)
            if unknown:
                raise InvalidParameterError(
                    f"unknown teleoperator parameters {unknown!r}; known: {sorted(known)!r}"
                )
            params = dataclasses.replace(params, **overrides)
        self.params = params
        self.name = str(name)
        self.rng = check_random_state(random_state)
        self._env = None

    @classmethod
    def from_preset(
        cls,
        name: str,
        random_state: Any = None,
        *,
        failure_modes: tuple[str, ...] = (),
        **overrides: Any,
    ) -> ScriptedTeleoperator:
        """A teleoperator with the parameters of preset ``name`` (see :data:`OPERATOR_PRESETS`).

        ``failure_modes`` (names of :data:`~ringrail.demos.presets.FAILURE_MODES`) are
        applied on top of the preset, then ``overrides``.

        Raises:
            ValueError: if ``name`` is not a preset (the message lists them).
        """
        if name not in OPERATOR_PRESETS:
            raise InvalidParameterError(
                f"unknown operator preset {name!r}; available: {sorted(OPERATOR_PRESETS)!r}"
            )
        params = OPERATOR_PRESETS[name].with_failure_modes(*failure_modes)
        label = name if not failure_modes else f"{name}+{'+'.join(failure_modes)}"
        return cls(params, random_state=random_state, name=label, **overrides)

    def to_dict(self) -> dict[str, Any]:
        """Name and parameters, for dataset metadata."""
        return {"name": self.name, "params": self.params.to_dict()}

    def suggested_steps(self, rail: Any, dt: float, factor: float = 2.0) -> int:
        """A time limit in control steps: ``factor`` times the nominal traversal time.

        The nominal time integrates ``(1 + curvature_slowdown * kappa(s)) / speed`` over
        the task segment ``[s_start, s_end]`` (the operator's intended pace, slowing in
        bends), plus one second to settle.

        Args:
            rail: The rail (``ringrail.geometry.Rail``).
            dt: Control period, seconds.
            factor: Slack for speed variation, lag and corrections.

        Raises:
            ValueError: if ``dt`` or ``factor`` is not a positive number.
        """
        for name, value in (("dt", dt), ("factor", factor)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise InvalidParameterError(f"{name} must be a positive number, got {value!r}")
        s0 = float(getattr(rail, "s_start", 0.0))
        s1 = float(getattr(rail, "s_end", rail.length))
        s = np.linspace(s0, s1, max(2, int((s1 - s0) / _TABLE_STEP)))
        pace = (
            1.0 + self.params.curvature_slowdown * np.asarray(rail.curvature(s))
        ) / self.params.speed
        seconds = float(np.sum(0.5 * (pace[1:] + pace[:-1]) * np.diff(s))) + 1.0
        return max(1, int(math.ceil(factor * seconds / float(dt))))

    @property
    def reset_options(self) -> dict[str, Any]:
        """Options this operator wants passed to ``env.reset`` (e.g. a fixed initial pose)."""
        return (
            {} if self.params.init_noise is None else {"init_noise": float(self.params.init_noise)}
        )

    # -- episode set-up -----------------------------------------------------------------
    def reset(self, env: Any, n_steps: int | None = None, random_state: Any = None) -> None:
        """Prepare an episode of at most ``n_steps`` steps on ``env`` (already reset).

        Spawns one generator per noise stream (tremor, drift, orientation error, speed
        modulation, disturbance pulses) from the episode's generator; each stream then
        draws lazily in fixed chunks, so the episode's commands do not depend on
        ``n_steps``: a shorter budget gives a prefix of the same episode.

        Args:
            env: The Gymnasium env (wrapped or not) of id ``ringrail/RingRail-v0`` in
                ``action_mode="pose"`` or ``"delta"``.
            n_steps: Step budget of the episode (the time limit); None for no limit.
            random_state: If given, the generator (or seed) for this episode; otherwise
                the operator's own generator is used.

        Raises:
            ValueError: if the env is in neither pose nor delta mode, or n_steps is not a
                positive int.
        """
        u = getattr(env, "unwrapped", env)
        mode = getattr(u, "action_mode", "pose")
        if mode not in ("pose", "delta"):
            raise InvalidParameterError(
                "ScriptedTeleoperator drives the env through action_mode='pose' or 'delta', got "
                f"action_mode={mode!r}"
            )
        self._mode = mode
        if mode == "delta":
            self._max_dpos = float(u.max_delta_pos)
            self._max_drot = float(u.max_delta_rot)
        if n_steps is not None:
            n_steps = check_scalar(n_steps, "n_steps", numbers.Integral, min_val=1)
        rng = self.rng if random_state is None else check_random_state(random_state)
        p = self.params
        self._env = u
        self.rail = u.rail
        self.dt = dt = float(u.dt)
        self._n = None if n_steps is None else int(n_steps)

        # Centreline table for fast local nearest-point search and curvature look-up.
        length = float(self.rail.length)
        m = max(3, int(math.ceil(length / _TABLE_STEP)) + 1)
        s_tab = np.linspace(0.0, length, m)
        self._s_tab = s_tab
        self._p_tab = np.asarray(self.rail.point(s_tab), dtype=float)
        self._t_tab = np.asarray(self.rail.tangent(s_tab), dtype=float)
        self._kappa_tab = np.asarray(self.rail.curvature(s_tab), dtype=float)
        # Threaded poses tabulated once: interpolating them is ~100x cheaper per step than
        # evaluating the spline, and exact to ~1 um at this spacing.
        pose_tab = np.asarray(self.rail.threaded_pose(s_tab), dtype=float)
        # Make neighbouring quaternions share a hemisphere so interpolation takes the short way.
        signs = np.cumprod(
            np.where(np.einsum("ij,ij->i", pose_tab[1:, 3:], pose_tab[:-1, 3:]) < 0, -1.0, 1.0)
        )
        pose_tab[1:, 3:] *= signs[:, None]
        self._pose_tab = pose_tab
        self.length = length
        # The task runs from s_start to s_end (lead-ins near the end posts excluded).
        self.s_end = float(getattr(self.rail, "s_end", length))
        self._s_goal = min(length, self.s_end + p.end_overshoot)

        # One generator per noise stream, each drawn lazily in fixed chunks: step k of every
        # stream is a function of the episode's generator alone, not of the step budget.
        seeds = np.random.SeedSequence(rng.integers(0, 2**63, size=4).tolist()).spawn(len(_STREAMS))
        g = {name: np.random.default_rng(seq) for name, seq in zip(_STREAMS, seeds)}
        self._tremor_pos = noise.TremorStream(dt, g["tremor_pos"], p.tremor_pos, p.tremor_band)
        self._tremor_rot = noise.TremorStream(dt, g["tremor_rot"], p.tremor_rot, p.tremor_band)
        self._drift = noise.OUStream(dt, g["drift"], p.drift_sigma, p.drift_tau, start="zero")
        self._tilt = noise.OUStream(dt, g["tilt"], p.tilt_sigma, p.tilt_tau, start="stationary")
        self._tilt_bias = g["tilt_bias"].normal(0.0, 1.0, 3) * p.tilt_bias
        self._log_speed = noise.OUStream(
            dt, g["speed"], 1.0, p.speed_variation_tau, dim=1, start="stationary"
        )
        self._pulse_train = noise.PulseTrain(
            dt,
            g["pulses"],
            p.disturbance_rate,
            p.disturbance_force,
            p.disturbance_duration,
            start_after=p.disturbance_start,
        )
        self._hand = noise.HandResponse(dt, p.hand_mass, p.hand_damping, p.hand_stiffness)
        # Attention lapses: a half-sine drift velocity (m/s) in a random direction.
        self._lapse_train = noise.PulseTrain(
            dt,
            g["lapses"],
            p.lapse_rate,
            p.lapse_speed,
            p.lapse_duration,
            start_after=p.disturbance_start,
        )
        self._lapse_offset = np.zeros(3)

        # Loop state: the hand starts where the ring is.
        start = np.asarray(u.tip_pose(), dtype=float)
        s0, _ = self.rail.closest(start[None, :3])
        self.s_plan = float(np.clip(s0[0], 0.0, self._s_goal))
        self._fb = np.zeros(3)
        self._lag = noise.FirstOrderLag(p.lag_tau, dt)
        self._lag.reset(start)
        delay = int(round(p.reaction_delay / dt))
        self._seen = [start[:3].copy()] * (delay + 1)  # FIFO of past ring positions
        self.k = 0
        self.applied_wrench = np.zeros(6)

    @property
    def pulses(self) -> list[tuple[int, int]]:
        """Disturbance pulses of this episode so far, as half-open step ranges
        ``(start, stop)``; a pulse still running is cut at the current step."""
        train = getattr(self, "_pulse_train", None)
        return [] if train is None else train.pulses_until(self.k)

    @property
    def lapses(self) -> list[tuple[int, int]]:
        """Attention lapses of this episode so far, as half-open step ranges (as :attr:`pulses`)."""
        train = getattr(self, "_lapse_train", None)
        return [] if train is None else train.pulses_until(self.k)

    # -- closed loop --------------------------------------------------------------------
    def _nearest(self, point: np.ndarray) -> int:
        """Index of the centreline table entry nearest to ``point`` near the plan."""
        j_plan = int(np.searchsorted(self._s_tab, self.s_plan))
        lo = max(0, j_plan - int(_SEARCH_BEHIND / _TABLE_STEP))
        hi = min(len(self._s_tab), j_plan + int(_SEARCH_AHEAD / _TABLE_STEP) + 1)
        d = self._p_tab[lo:hi] - point
        return lo + int(np.argmin(np.einsum("ij,ij->i", d, d)))

    def _aim(self, s: float) -> np.ndarray:
        """Threaded pose at arc length ``s`` (clamped to [0, goal]), shape (7,)."""
        s = min(max(s, 0.0), self._s_goal)
        tab = self._s_tab
        j = min(max(int(np.searchsorted(tab, s)) - 1, 0), len(tab) - 2)
        w = (s - tab[j]) / (tab[j + 1] - tab[j])
        pose = (1.0 - w) * self._pose_tab[j] + w * self._pose_tab[j + 1]
        pose[3:] /= math.sqrt(float(pose[3:] @ pose[3:]))
        return pose

    def act(self, info: Mapping[str, Any] | None = None) -> np.ndarray:
        """The next action.

        In ``"pose"`` mode an absolute target ring-centre pose, shape (7,); in ``"delta"``
        mode the normalised change of the env's target pose, shape (6,).

        Args:
            info: The ``info`` dict of the last ``env.reset``/``env.step``; its
                ``"tip_pose"`` is what the operator sees (the env's ``tip_pose()`` is
                read if absent), and in delta mode its ``"target_pose"`` is the pose the
                change applies to.

        Raises:
            OperatorStateError: (a RuntimeError) if called before :meth:`reset` or beyond
                the step budget.
        """
        if self._env is None:
            raise OperatorStateError("call reset(env, n_steps) before act()")
        k = self.k
        if self._n is not None and k >= self._n:
            raise OperatorStateError(
                f"step budget of {self._n} steps exhausted; call reset() again"
            )
        p = self.params
        dt = self.dt
        tip = info.get("tip_pose") if info is not None else None
        tip = np.asarray(self._env.tip_pose() if tip is None else tip, dtype=float)
        self._seen.append(tip[:3].copy())
        seen = self._seen.pop(0)

        # An attention lapse: the hand drifts across the wire, and nothing is corrected.
        j_plan = min(int(np.searchsorted(self._s_tab, self.s_plan)), len(self._s_tab) - 1)
        lapse = self._lapse_train.force(k)
        lapsing = bool(lapse.any())
        if lapsing:
            tan_plan = self._t_tab[j_plan]
            self._lapse_offset += dt * (lapse - np.dot(lapse, tan_plan) * tan_plan)

        # Visual feedback: integrate the cross-track error of the delayed view.
        if not lapsing:
            j = self._nearest(seen)
            err = self._p_tab[j] - seen
            tan = self._t_tab[j]
            err -= np.dot(err, tan) * tan
            self._fb += p.feedback_gain * dt * err

        # Intended progress, slowed in bends and modulated in speed.
        # Mean-one log-normal modulation of the speed.
        speed_mod = math.exp(p.speed_variation * self._log_speed[k][0] - 0.5 * p.speed_variation**2)
        v = p.speed * speed_mod / (1.0 + p.curvature_slowdown * self._kappa_tab[j_plan])
        self.s_plan = min(self.s_plan + v * dt, self._s_goal)
        desired = self._aim(self.s_plan + v * p.lookahead)
        desired[:3] += self._fb + self._drift[k] + self._lapse_offset
        desired[3:] = quat_mul(desired[3:], quat_from_rotvec(self._tilt[k] + self._tilt_bias))

        force = self._pulse_train.force(k)
        if p.disturbance_target == "command":
            disp = p.motion_scale * self._hand(force)
        else:
            disp = 0.0
            self.applied_wrench = np.concatenate([force, np.zeros(3)])
            self._env.set_external_wrench(self.applied_wrench)
        hand = self._lag(desired)
        action = hand
        action[:3] += self._tremor_pos[k] + disp
        action[3:] = quat_mul(action[3:], quat_from_rotvec(self._tremor_rot[k]))
        action[3:] /= np.linalg.norm(action[3:])

        self.k = k + 1
        self.command = action
        if self._mode == "delta":
            return self._to_delta(action, info)
        return action

    def _to_delta(self, command: np.ndarray, info: Mapping[str, Any] | None) -> np.ndarray:
        """Express the pose ``command`` (7,) as a delta action (6,) on the env's target."""
        target = None if info is None else info.get("target_pose")
        if target is None:
            raise InvalidParameterError(
                "delta mode needs info['target_pose'] (the env's current target pose)"
            )
        target = np.asarray(target, dtype=float)
        dpos = (command[:3] - target[:3]) / self._max_dpos
        # The env applies the rotation on the left: q_new = exp(r) * q_target.
        rot = quat_to_rotvec(quat_mul(command[3:], quat_conj(target[3:]))) / self._max_drot
        return np.clip(np.concatenate([dpos, rot]), -1.0, 1.0)
