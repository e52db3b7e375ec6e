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
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from ringrail.demos import noise
from ringrail._validation import check_random_state
from ringrail.errors import InvalidParameterError
from ringrail.demos._quat import quat_conj, quat_from_rotvec, quat_mul, quat_to_rotvec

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
_STREAMS = ("tremor_pos", "tremor_rot", "drift", "tilt", "tilt_bias", "speed", "pulses")


@dataclass(frozen=True)
class TeleopParams:
    """Parameters of :class:`ScriptedTeleoperator`; lengths in metres, times in seconds.

    Attributes:
        speed: Nominal speed of the ring along the wire, m/s.
        speed_variation: Standard deviation of the log of the slow speed modulation.
        speed_variation_tau: Correlation time of the speed modulation, s.
        curvature_slowdown: Slowing in bends, m: speed is divided by
            ``1 + curvature_slowdown * kappa`` (kappa in 1/m). 0 = no slowing.
        lookahead: Anticipation, s: the operator aims at the centreline point
            ``speed * lookahead`` ahead of the intended progress.
        reaction_delay: Delay of the visual feedback, s (a human reaction time).
        feedback_gain: Gain of the integral correction of the seen cross-track error, 1/s.
        lag_tau: Time constant of the hand's first-order lag, s.
        tremor_pos: RMS physiological tremor of the commanded position per axis, m.
        tremor_rot: RMS tremor of the commanded orientation per axis, rad.
        tremor_band: Tremor frequency band (low, high), Hz.
        drift_sigma: Stationary std of the slow positional drift per axis, m.
        drift_tau: Correlation time of the drift, s.
        tilt_sigma: Stationary std of the ring's orientation error per axis (ring frame), rad.
        tilt_tau: Correlation time of the orientation error, s.
        tilt_bias: Std of a constant per-demonstration orientation error per axis, rad.
        disturbance_rate: Poisson rate of pulse onsets, per second, counted while no pulse is
            running (pulses never overlap; see :func:`noise.disturbance_pulses`).
        disturbance_force: Peak force of a pulse, N (on the master, or on the instrument).
        disturbance_duration: Duration of a pulse, s (half-sine profile).
        disturbance_start: No pulse before this time, s.
        disturbance_target: "command" (force on the master hand, reaches the PSM as a
            displaced command) or "instrument" (external force on the PSM's instrument).
        motion_scale: Master-to-PSM motion scaling applied to the hand's displacement.
        hand_mass: Effective mass of the operator's hand-arm on the master, kg.
        hand_damping: Damping of the hand-arm, N·s/m.
        hand_stiffness: Stiffness of the hand-arm, N/m.
        end_overshoot: How far past the task's end (``rail.s_end``) the operator aims, m,
            so the ring actually reaches the end despite the lag (less than the rail's
            ``lead_length`` minus the ring's tube and wire radii, or it hits the end post).
        init_noise: Initial-pose noise passed to ``env.reset(options={"init_noise": ...})``;
            None leaves the environment's default, 0.0 gives the same initial pose every time.
    """

    speed: float = 0.01
    speed_variation: float = 0.1
    speed_variation_tau: float = 2.0
    curvature_slowdown: float = 0.0
    lookahead: float = 0.2
    reaction_delay: float = 0.15
    feedback_gain: float = 1.0
    lag_tau: float = 0.2
    tremor_pos: float = 1e-4
    tremor_rot: float = 5e-3
    tremor_band: tuple[float, float] = (8.0, 12.0)
    drift_sigma: float = 2e-4
    drift_tau: float = 3.0
    tilt_sigma: float = 0.02
    tilt_tau: float = 2.0
    tilt_bias: float = 0.0
    disturbance_rate: float = 0.0
    disturbance_force: float = 0.0
    disturbance_duration: float = 0.3
    disturbance_start: float = 1.0
    disturbance_target: str = "command"
    motion_scale: float = 0.3
    hand_mass: float = 1.0
    hand_damping: float = 25.0
    hand_stiffness: float = 400.0
    end_overshoot: float = 0.003
    init_noise: float | None = None

    _POSITIVE = ("speed", "speed_variation_tau", "drift_tau", "tilt_tau", "disturbance_duration",
                 "motion_scale", "hand_mass", "hand_damping", "hand_stiffness")
    _NON_NEGATIVE = ("speed_variation", "curvature_slowdown", "lookahead", "reaction_delay",
                     "feedback_gain", "lag_tau", "tremor_pos", "tremor_rot", "drift_sigma",
                     "tilt_sigma", "tilt_bias", "disturbance_rate", "disturbance_force",
                     "disturbance_start", "end_overshoot")

    def __post_init__(self) -> None:
        for name in self._POSITIVE + self._NON_NEGATIVE:
            value = getattr(self, name)
            ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
            if not ok or value < 0 or (name in self._POSITIVE and value == 0):
                kind = "positive" if name in self._POSITIVE else "non-negative"
                raise ValueError(f"{name} must be a {kind} finite number, got {value!r}")
        band = tuple(self.tremor_band)
        if len(band) != 2 or not all(isinstance(b, (int, float)) for b in band) or not 0 < band[0] < band[1]:
            raise ValueError(f"tremor_band must be (low, high) Hz with 0 < low < high, got {self.tremor_band!r}")
        object.__setattr__(self, "tremor_band", (float(band[0]), float(band[1])))
        if self.disturbance_target not in ("command", "instrument"):
            raise ValueError(
                f"disturbance_target must be 'command' or 'instrument', got {self.disturbance_target!r}")
        if self.init_noise is not None and not (
                isinstance(self.init_noise, (int, float)) and math.isfinite(self.init_noise)
                and self.init_noise >= 0):
            raise ValueError(f"init_noise must be None or a non-negative number, got {self.init_noise!r}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict of every parameter (tuples as lists)."""
        d = dataclasses.asdict(self)
        d["tremor_band"] = list(self.tremor_band)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "TeleopParams":
        """Inverse of :meth:`to_dict`; unknown keys raise ValueError."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f"unknown teleoperator parameters {unknown!r}; known: {sorted(names)!r}")
        d = dict(d)
        if "tremor_band" in d:
            d["tremor_band"] = tuple(d["tremor_band"])
        return cls(**d)


# Presets: values chosen to span the study's spectrum (see docs/demos.md for the measured
# outcome mix). Positions in metres at the PSM; a dVRK ring-and-rail task has a few
# millimetres of clearance, so sub-millimetre noise is a skilled hand.
OPERATOR_PRESETS: dict[str, TeleopParams] = {
    # Anticipating, slows down in bends, quick corrections, steady hand: no contact.
    "expert": TeleopParams(
        speed=0.018, speed_variation=0.08, curvature_slowdown=0.015, lookahead=0.15,
        reaction_delay=0.12, feedback_gain=1.5, lag_tau=0.12, tremor_pos=4e-5, tremor_rot=2e-3,
        drift_sigma=8e-5, tilt_sigma=0.01),
    # Faster, less anticipation and slowing, more lag and noise: near misses in bends.
    "intermediate": TeleopParams(
        speed=0.025, speed_variation=0.12, curvature_slowdown=0.006, lookahead=0.12,
        reaction_delay=0.2, feedback_gain=1.0, lag_tau=0.3, tremor_pos=1e-4, tremor_rot=4e-3,
        drift_sigma=2.5e-4, tilt_sigma=0.03),
    # Fast, no anticipation, no slowing, slow and delayed corrections: contacts in bends.
    "novice": TeleopParams(
        speed=0.028, speed_variation=0.2, curvature_slowdown=0.0, lookahead=0.05,
        reaction_delay=0.3, feedback_gain=1.0, lag_tau=0.4, tremor_pos=2e-4, tremor_rot=8e-3,
        drift_sigma=4e-4, tilt_sigma=0.06, tilt_bias=0.03),
    # A skilled operator whose hand is knocked on the master now and then.
    "perturbed": TeleopParams(
        speed=0.018, speed_variation=0.08, curvature_slowdown=0.015, lookahead=0.15,
        reaction_delay=0.12, feedback_gain=1.5, lag_tau=0.12, tremor_pos=4e-5, tremor_rot=2e-3,
        drift_sigma=8e-5, tilt_sigma=0.01,
        disturbance_rate=0.2, disturbance_force=5.0, disturbance_duration=0.3),
    # The study's protocol: same initial pose every time, occasional disturbances on the
    # master, an operator at the edge of their skill in the tight bends: a mix of
    # successful and failed demonstrations.
    "study": TeleopParams(
        speed=0.026, speed_variation=0.12, curvature_slowdown=0.006, lookahead=0.12,
        reaction_delay=0.2, feedback_gain=1.0, lag_tau=0.32, tremor_pos=1e-4, tremor_rot=4e-3,
        drift_sigma=2.5e-4, tilt_sigma=0.03,
        disturbance_rate=0.15, disturbance_force=3.0, disturbance_duration=0.3, init_noise=0.0),
}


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

    def __init__(self, params: TeleopParams | None = None, *, random_state: Any = None,
                 name: str = "custom", **overrides: Any) -> None:
        if params is None:
            params = TeleopParams()
        if not isinstance(params, TeleopParams):
            raise ValueError(f"params must be a TeleopParams, got {params!r}")
        if overrides:
            known = {f.name for f in dataclasses.fields(TeleopParams)}
            unknown = sorted(set(overrides) - known)
            if unknown:
                raise ValueError(f"unknown teleoperator parameters {unknown!r}; known: {sorted(known)!r}")
            params = dataclasses.replace(params, **overrides)
        self.params = params
        self.name = str(name)
        self.rng = check_random_state(random_state)
        self._env = None

    @classmethod
    def from_preset(cls, name: str, random_state: Any = None, **overrides: Any) -> "ScriptedTeleoperator":
        """A teleoperator with the parameters of preset ``name`` (see :data:`OPERATOR_PRESETS`).

        Raises:
            ValueError: if ``name`` is not a preset (the message lists them).
        """
        if name not in OPERATOR_PRESETS:
            raise ValueError(f"unknown operator preset {name!r}; available: {sorted(OPERATOR_PRESETS)!r}")
        return cls(OPERATOR_PRESETS[name], random_state=random_state, name=name, **overrides)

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
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        s0 = float(getattr(rail, "s_start", 0.0))
        s1 = float(getattr(rail, "s_end", rail.length))
        s = np.linspace(s0, s1, max(2, int((s1 - s0) / _TABLE_STEP)))
        pace = (1.0 + self.params.curvature_slowdown * np.asarray(rail.curvature(s))) / self.params.speed
        seconds = float(np.sum(0.5 * (pace[1:] + pace[:-1]) * np.diff(s))) + 1.0
        return max(1, int(math.ceil(factor * seconds / float(dt))))

    @property
    def reset_options(self) -> dict[str, Any]:
        """Options this operator wants passed to ``env.reset`` (e.g. a fixed initial pose)."""
        return {} if self.params.init_noise is None else {"init_noise": float(self.params.init_noise)}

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
            raise ValueError(
                f"ScriptedTeleoperator drives the env through action_mode='pose' or 'delta', got action_mode={mode!r}")
        self._mode = mode
        if mode == "delta":
            self._max_dpos = float(u.max_delta_pos)
            self._max_drot = float(u.max_delta_rot)
        if n_steps is not None and (not isinstance(n_steps, (int, np.integer))
                                    or isinstance(n_steps, bool) or n_steps < 1):
            raise InvalidParameterError(f"n_steps must be a positive integer or None, got {n_steps!r}")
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
        signs = np.cumprod(np.where(np.einsum("ij,ij->i", pose_tab[1:, 3:], pose_tab[:-1, 3:]) < 0, -1.0, 1.0))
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
        self._log_speed = noise.OUStream(dt, g["speed"], 1.0, p.speed_variation_tau, dim=1,
                                         start="stationary")
        self._pulse_train = noise.PulseTrain(dt, g["pulses"], p.disturbance_rate, p.disturbance_force,
                                             p.disturbance_duration, start_after=p.disturbance_start)
        self._hand = noise.HandResponse(dt, p.hand_mass, p.hand_damping, p.hand_stiffness)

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
            RuntimeError: if called before :meth:`reset` or beyond the step budget.
        """
        if self._env is None:
            raise RuntimeError("call reset(env, n_steps) before act()")
        k = self.k
        if self._n is not None and k >= self._n:
            raise RuntimeError(f"step budget of {self._n} steps exhausted; call reset() again")
        p = self.params
        dt = self.dt
        tip = info.get("tip_pose") if info is not None else None
        tip = np.asarray(self._env.tip_pose() if tip is None else tip, dtype=float)
        self._seen.append(tip[:3].copy())
        seen = self._seen.pop(0)

        # Visual feedback: integrate the cross-track error of the delayed view.
        j = self._nearest(seen)
        err = self._p_tab[j] - seen
        tan = self._t_tab[j]
        err -= np.dot(err, tan) * tan
        self._fb += p.feedback_gain * dt * err

        # Intended progress, slowed in bends and modulated in speed.
        j_plan = min(int(np.searchsorted(self._s_tab, self.s_plan)), len(self._s_tab) - 1)
        # Mean-one log-normal modulation of the speed.
        speed_mod = math.exp(p.speed_variation * self._log_speed[k][0] - 0.5 * p.speed_variation ** 2)
        v = p.speed * speed_mod / (1.0 + p.curvature_slowdown * self._kappa_tab[j_plan])
        self.s_plan = min(self.s_plan + v * dt, self._s_goal)
        desired = self._aim(self.s_plan + v * p.lookahead)
        desired[:3] += self._fb + self._drift[k]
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
            raise ValueError("delta mode needs info['target_pose'] (the env's current target pose)")
        target = np.asarray(target, dtype=float)
        dpos = (command[:3] - target[:3]) / self._max_dpos
        # The env applies the rotation on the left: q_new = exp(r) * q_target.
        rot = quat_to_rotvec(quat_mul(command[3:], quat_conj(target[3:]))) / self._max_drot
        return np.clip(np.concatenate([dpos, rot]), -1.0, 1.0)
