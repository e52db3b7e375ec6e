"""Parameters of the scripted teleoperator (:class:`TeleopParams`) and its presets.

Plain data (no NumPy, SciPy or MuJoCo), so that the command line can list the presets
without importing the model that runs them (:mod:`ringrail.demos.teleop`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ringrail._validation import check_scalar
from ringrail.errors import InvalidParameterError

__all__ = ["TeleopParams", "OPERATOR_PRESETS", "FAILURE_MODES"]

# The operators' failure modes, each a named set of parameters. A scenario mixes them:
# ``TeleopParams(...).with_failure_modes("drift_into_wire", "transient_push")`` or
# ``ScriptedTeleoperator.from_preset("expert", failure_modes=(...))``. Modes set disjoint
# fields, so any mix is well defined; docs/demos.md gives the measured effect of each.
FAILURE_MODES: dict[str, dict[str, Any]] = {
    # Brief knocks on the master hand: half-sine 5 N pulses, 0.2 /s (the `perturbed` preset).
    "transient_push": {
        "disturbance_rate": 0.2,
        "disturbance_force": 5.0,
        "disturbance_duration": 0.3,
    },
    # Attention lapses: the hand drifts across the wire (peak 8 mm/s, 0.8 s, ~4 mm) without
    # visual correction; once the lapse ends the operator sees the error and corrects it.
    "drift_into_wire": {"lapse_rate": 0.08, "lapse_speed": 0.008, "lapse_duration": 0.8},
    # Fast, no anticipation, no slowing in bends, a slow hand: the lag cuts every bend by
    # about kappa (v tau)^2 / 2 (the `novice` preset's motion).
    "corner_cutting": {
        "speed": 0.028,
        "curvature_slowdown": 0.0,
        "lookahead": 0.05,
        "lag_tau": 0.4,
    },
    # Errors are seen late and corrected slowly (the `novice` preset's feedback).
    "late_correction": {"reaction_delay": 0.3, "feedback_gain": 1.0},
}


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
        lapse_rate: Poisson rate of attention lapses, per second while none runs (0 = none).
        lapse_speed: Peak speed of the hand's drift across the wire during a lapse, m/s
            (half-sine profile in a random direction across the wire; no visual correction
            while it lasts).
        lapse_duration: Duration of a lapse, s.
        failure_modes: Names of the :data:`FAILURE_MODES` applied to these parameters (set
            by :meth:`with_failure_modes`; recorded so that a dataset says how it fails).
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
    lapse_rate: float = 0.0
    lapse_speed: float = 0.0
    lapse_duration: float = 0.8
    failure_modes: tuple[str, ...] = ()

    _POSITIVE = (
        "speed",
        "speed_variation_tau",
        "drift_tau",
        "tilt_tau",
        "disturbance_duration",
        "motion_scale",
        "hand_mass",
        "hand_damping",
        "hand_stiffness",
        "lapse_duration",
    )
    _NON_NEGATIVE = (
        "speed_variation",
        "curvature_slowdown",
        "lookahead",
        "reaction_delay",
        "feedback_gain",
        "lag_tau",
        "tremor_pos",
        "tremor_rot",
        "drift_sigma",
        "tilt_sigma",
        "tilt_bias",
        "disturbance_rate",
        "disturbance_force",
        "disturbance_start",
        "end_overshoot",
        "lapse_rate",
        "lapse_speed",
    )

    def __post_init__(self) -> None:
        for name in self._POSITIVE + self._NON_NEGATIVE:
            closed = "neither" if name in self._POSITIVE else "left"
            check_scalar(getattr(self, name), name, min_val=0, closed=closed)
        band = tuple(self.tremor_band)
        if (
            len(band) != 2
            or not all(isinstance(b, (int, float)) for b in band)
            or not 0 < band[0] < band[1]
        ):
            raise InvalidParameterError(
                f"tremor_band must be (low, high) Hz with 0 < low < high, got {self.tremor_band!r}"
            )
        object.__setattr__(self, "tremor_band", (float(band[0]), float(band[1])))
        if self.disturbance_target not in ("command", "instrument"):
            raise InvalidParameterError(
                "disturbance_target must be 'command' or 'instrument', got "
                f"{self.disturbance_target!r}"
            )
        if self.init_noise is not None and not (
            isinstance(self.init_noise, (int, float))
            and math.isfinite(self.init_noise)
            and self.init_noise >= 0
        ):
            raise InvalidParameterError(
                f"init_noise must be None or a non-negative number, got {self.init_noise!r}"
            )
        modes = self.failure_modes
        if isinstance(modes, str) or not all(m in FAILURE_MODES for m in modes):
            raise InvalidParameterError(
                f"failure_modes must be a sequence of {sorted(FAILURE_MODES)!r}, got {modes!r}"
            )
        object.__setattr__(self, "failure_modes", tuple(modes))

    def with_failure_modes(self, *modes: str) -> TeleopParams:
        """These parameters with the named :data:`FAILURE_MODES` applied (and recorded).

        Raises:
            ValueError: on an unknown mode name.
        """
        changes: dict[str, Any] = {}
        for mode in modes:
            if mode not in FAILURE_MODES:
                raise InvalidParameterError(
                    f"unknown failure mode {mode!r}; available: {sorted(FAILURE_MODES)!r}"
                )
            changes.update(FAILURE_MODES[mode])
        recorded = self.failure_modes + tuple(m for m in modes if m not in self.failure_modes)
        return dataclasses.replace(self, **changes, failure_modes=recorded)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict of every parameter (tuples as lists)."""
        d = dataclasses.asdict(self)
        d["tremor_band"] = list(self.tremor_band)
        d["failure_modes"] = list(self.failure_modes)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> TeleopParams:
        """Inverse of :meth:`to_dict`; unknown keys raise InvalidParameterError."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise InvalidParameterError(
                f"unknown teleoperator parameters {unknown!r}; known: {sorted(names)!r}"
            )
        d = dict(d)
        if "tremor_band" in d:
            d["tremor_band"] = tuple(d["tremor_band"])
        if "failure_modes" in d:
            d["failure_modes"] = tuple(d["failure_modes"])
        return cls(**d)


# Presets: values chosen to span the study's spectrum (see docs/demos.md for the measured
# outcome mix). Positions in metres at the PSM; a dVRK ring-and-rail task has a few
# millimetres of clearance, so sub-millimetre noise is a skilled hand.
_EXPERT = TeleopParams(
    speed=0.018,
    speed_variation=0.08,
    curvature_slowdown=0.015,
    lookahead=0.15,
    reaction_delay=0.12,
    feedback_gain=1.5,
    lag_tau=0.12,
    tremor_pos=4e-5,
    tremor_rot=2e-3,
    drift_sigma=8e-5,
    tilt_sigma=0.01,
)
_INTERMEDIATE = TeleopParams(
    speed=0.025,
    speed_variation=0.12,
    curvature_slowdown=0.006,
    lookahead=0.12,
    reaction_delay=0.2,
    feedback_gain=1.0,
    lag_tau=0.3,
    tremor_pos=1e-4,
    tremor_rot=4e-3,
    drift_sigma=2.5e-4,
    tilt_sigma=0.03,
)

OPERATOR_PRESETS: dict[str, TeleopParams] = {
    # Anticipating, slows down in bends, quick corrections, steady hand: no contact.
    "expert": _EXPERT,
    # Faster, less anticipation and slowing, more lag and noise: near misses in bends.
    "intermediate": _INTERMEDIATE,
    # Fast, no anticipation, no slowing, slow and delayed corrections: contacts in bends.
    "novice": TeleopParams(
        speed_variation=0.2,
        tremor_pos=2e-4,
        tremor_rot=8e-3,
        drift_sigma=4e-4,
        tilt_sigma=0.06,
        tilt_bias=0.03,
    ).with_failure_modes("corner_cutting", "late_correction"),
    # A skilled operator whose hand is knocked on the master now and then.
    "perturbed": _EXPERT.with_failure_modes("transient_push"),
    # The study's protocol: same initial pose every time, occasional disturbances on the
    # master, an operator at the edge of their skill in the tight bends: a mix of
    # successful and failed demonstrations (its own, milder, pushes and corner cutting):
    # the intermediate hand, a little faster and laggier.
    "study": dataclasses.replace(
        _INTERMEDIATE,
        speed=0.026,
        lag_tau=0.32,
        disturbance_rate=0.15,
        disturbance_force=3.0,
        disturbance_duration=0.3,
        init_noise=0.0,
    ),
}
