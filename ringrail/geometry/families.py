"""Rail families with graded difficulty, sampled deterministically per seed.

Four families, each a recipe of arcs (bent as a wire bender would) lifted into 3-D:

``planar``
    General bends on a gently undulating wire. Difficulty tightens the bends (smallest
    nominal radius 30 -> 7 mm), widens the turns (up to 60 -> 130 deg) and lengthens
    the wire (0.15-0.20 -> 0.30-0.38 m: on shorter hard rails the three default
    learners all succeeded).
``omega``
    Gentle bends with Omega loops whose two legs pass close together at the neck.
    Difficulty adds loops (1 at easy, 2 from 0.5, 3 at hard: each loop turns the ring
    through about a full turn with two reversals of the bend, and the loops are what
    makes the family hard), then, from 0.5 on, narrows the neck (leg-to-leg centreline
    gap 10.2-10.6 -> 8.2-8.6 mm: a centred ring keeps 3 mm on a lone wire, ~1.3 mm to
    the other leg at the hardest) and tightens the loops' feet (radius 12-14 -> 8-9 mm).
``tight``
    Runs of tight bends, mostly S-bends. Difficulty adds more (3, 4 at medium, 9 at
    hard), tightens them (nominal radius 15 -> 9 mm; the ring's core radius is 5 mm),
    turns each further (60-90 -> 100-150 deg), shortens the straights between them
    (6-10 -> 2-4 mm) and, at hard, puts a gentle turn before every third instead of every
    second. The number of bends matters more than their radius: the operators slow
    down in bends, and during tuning nine 8 mm bends failed fewer demonstrations per
    bend than five 11.5 mm ones.
``spatial``
    A 3-D wire that climbs, dips and bends while it does, so the ring must tilt and
    turn about the wire. Its height profile is a long climb and descent (0.8-1.5
    periods) with shorter dips on it. Difficulty steepens both (largest slope
    ~0.15 -> ~0.55, i.e. 9 -> 33 deg) and makes the dips shorter (2-3 -> 4-6 per wire, so
    crests and troughs bend sharply); in plan it is bent like ``tight`` at the same
    difficulty.

The numbers were tuned so that the scripted ``study`` operator's demonstrations fail more
often from easy to medium to hard in every family, on development rails (seeds 0-7);
docs/rails.md reports the rates on test rails (seeds >= 1000).

Difficulty is a number in [0, 1] or a level name (:data:`LEVELS`: easy 0, medium 0.5,
hard 1). A candidate is built into a :class:`~ringrail.geometry.Rail` (which refuses an
infeasible one) and, when a ``usable`` predicate is given, checked by it (the arm's
reach: :func:`ringrail.envs.reach.unusable_reason`); a refused candidate is replaced by
the next one drawn from the same generator, so a seed always names the same rail.
"""

from __future__ import annotations

import numbers
from collections.abc import Callable
from typing import Any

import numpy as np

from ringrail._validation import check_random_state, check_scalar, validate_params
from ringrail.errors import InvalidParameterError, SceneError
from ringrail.geometry import paths
from ringrail.geometry.rail import Rail
from ringrail.geometry.spec import DEFAULT_WIRE_HEIGHT, RailSpec

FAMILIES = ("planar", "omega", "tight", "spatial")
LEVELS = {"easy": 0.0, "medium": 0.5, "hard": 1.0}
# The wire must fit on the trainer's plate and inside the PSM's reach from its RCM
# (above the centre of its bounding box): no point farther than this from that centre.
MAX_RADIUS = 0.11
# The height profile fades to level over this arc length at each end (metres).
LEVEL_ENDS = 0.02
# Heading stays within this of the start (degrees): the instrument roll covers it.
MAX_HEADING = 150.0


def difficulty_value(difficulty: Any, name: str = "difficulty") -> float:
    """A level name or a number in [0, 1] as the number.

    Raises:
        InvalidParameterError: anything else (listing the level names).
    """
    if isinstance(difficulty, str):
        if difficulty not in LEVELS:
            raise InvalidParameterError(
                f"{name} must be one of {sorted(LEVELS)!r} or a number in [0, 1], "
                f"got {difficulty!r}"
            )
        return LEVELS[difficulty]
    return check_scalar(difficulty, name, numbers.Real, min_val=0.0, max_val=1.0)


def _lerp(a: float, b: float, d: float) -> float:
    return a + (b - a) * d


def _turns(
    rng: np.random.Generator,
    pieces: list,
    heading: float,
    radius: tuple[float, float],
    turn: tuple[float, float],
    straight_p: float = 0.3,
) -> float:
    """Append one arc (and maybe a straight run) keeping the heading bounded; returns heading."""
    r = rng.uniform(*radius)
    deg = rng.uniform(*turn) * rng.choice([-1.0, 1.0])
    if abs(heading + deg) > MAX_HEADING:
        deg = -deg
    pieces.append(paths.arc(r, deg))
    if rng.random() < straight_p:
        pieces.append(paths.straight(rng.uniform(0.005, 0.02)))
    return heading + deg


def _length(pieces: list) -> float:
    return float(sum(p[0] for p in pieces))


def _planar(rng: np.random.Generator, d: float) -> tuple[list, dict]:
    pieces, heading = [paths.straight(0.015)], 0.0
    target = rng.uniform(_lerp(0.15, 0.30, d), _lerp(0.20, 0.38, d))
    r_lo = _lerp(0.030, 0.007, d)
    while _length(pieces) < target - 0.015:
        heading = _turns(
            rng, pieces, heading, (r_lo, r_lo * 2.5), (_lerp(20, 50, d), _lerp(60, 130, d))
        )
    return pieces, {"bump": rng.uniform(0.0, 0.003), "n_bumps": rng.uniform(0.5, 2.0)}


def _omega(rng: np.random.Generator, d: float) -> tuple[list, dict]:
    pieces, heading = [paths.straight(0.015)], 0.0
    # Loops are what make an Omega rail hard for the scripted operator (each one turns the
    # ring through ~360 deg with two reversals); the neck narrows from medium on.
    n_loops = 1 + int(d >= 0.5) + int(d >= 1.0)
    target = rng.uniform(0.06, 0.10) + 0.11 * n_loops
    d_neck = max(0.0, 2.0 * d - 1.0)  # 0 up to medium, 1 at hard
    gap_hi = _lerp(0.0106, 0.0086, d_neck)
    loops_at = set(range(2, 2 + 2 * n_loops, 2))
    k = 0
    while _length(pieces) < target - 0.015 or k < max(loops_at):
        k += 1
        if k in loops_at:
            foot = rng.uniform(_lerp(0.012, 0.008, d_neck), _lerp(0.014, 0.009, d_neck))
            bulb = rng.uniform(_lerp(0.016, 0.013, d_neck), _lerp(0.019, 0.015, d_neck))
            gap = rng.uniform(gap_hi - 0.0004, gap_hi)
            pieces += paths.omega_loop(foot, bulb, paths.omega_neck_for_gap(foot, bulb, gap))
            pieces.append(paths.straight(rng.uniform(0.006, 0.012)))
        else:
            heading = _turns(rng, pieces, heading, (0.025, 0.06), (20, 60))
    return pieces, {"bump": rng.uniform(0.0, 0.003), "n_bumps": rng.uniform(0.5, 2.0)}


def _tight(rng: np.random.Generator, d: float) -> tuple[list, dict]:
    pieces, heading = [paths.straight(0.015)], 0.0
    n_tight = int(3.5 + 6 * d**3)  # 3, 4, 9 at easy, medium, hard
    r_tight = _lerp(0.015, 0.009, d)
    for k in range(n_tight):
        if k % (2 + int(d)) == 0:  # a gentle turn before every second (hard: third) one
            heading = _turns(rng, pieces, heading, (0.02, 0.04), (30, 90), straight_p=0.3)
        # A tight arc with a short straight after it; turns alternate in sense more
        # often than not (S-bends), and turn further with difficulty.
        deg = rng.uniform(_lerp(60, 100, d), _lerp(90, 150, d))
        sign = -np.sign(heading) if heading else rng.choice([-1.0, 1.0])
        if rng.random() < 0.3 and abs(heading - sign * deg) <= MAX_HEADING:
            sign = -sign
        if abs(heading + sign * deg) > MAX_HEADING:
            sign = -sign
        pieces.append(paths.arc(rng.uniform(r_tight, 1.2 * r_tight), sign * deg))
        pieces.append(paths.straight(rng.uniform(_lerp(0.006, 0.002, d), _lerp(0.010, 0.004, d))))
        heading += sign * deg
    return pieces, {"bump": rng.uniform(0.0, 0.003), "n_bumps": rng.uniform(0.5, 2.0)}


def _spatial(rng: np.random.Generator, d: float) -> tuple[list, dict]:
    # In plan, the tight family's bends at the same difficulty: the climbs alone do not
    # make a wire harder to follow (a bend on a slope is gentler in 3-D), bends do.
    pieces, _ = _tight(rng, d)
    # A long climb and descent plus shorter dips on it: the short ones crest and dip more
    # sharply (vertical bends) at the same slope. Each takes half the slope budget.
    slope = rng.uniform(0.8, 1.0) * _lerp(0.15, 0.55, d)
    n_long = rng.uniform(0.8, 1.5)
    n_short = rng.uniform(_lerp(2.0, 4.0, d), _lerp(3.0, 6.0, d))
    # A sinusoid of amplitude A over n periods of length L climbs at most 2 pi n A / L.
    amp = [0.5 * slope * _length(pieces) / (2.0 * np.pi * n) for n in (n_long, n_short)]
    return pieces, {"bump": amp, "n_bumps": [n_long, n_short], "max_slope": slope}


_RECIPES: dict[str, Callable[[np.random.Generator, float], tuple[list, dict]]] = {
    "planar": _planar,
    "omega": _omega,
    "tight": _tight,
    "spatial": _spatial,
}


def _candidate(
    family: str, d: float, rng: np.random.Generator, name: str, overrides: dict[str, Any]
) -> RailSpec:
    pieces, lift = _RECIPES[family](rng, d)
    pieces.append(paths.straight(0.015))
    xy = paths.turtle_path(pieces)
    radius = float(np.max(np.linalg.norm(xy - 0.5 * (xy.min(axis=0) + xy.max(axis=0)), axis=1)))
    if radius > MAX_RADIUS:
        raise SceneError(f"the wire reaches {radius:.3f} m from its centre (> {MAX_RADIUS} m)")
    # Keep the lowest point >= 15 mm over the plate whatever the profile's amplitude.
    amp = np.atleast_1d(lift["bump"])
    height = max(DEFAULT_WIRE_HEIGHT, 0.015 + float(amp.sum())) + rng.uniform(-0.003, 0.006)
    pts = paths.lift(
        xy,
        height,
        bump=amp,
        n_bumps=lift["n_bumps"],
        phase=rng.uniform(0.0, 2.0 * np.pi, len(amp)),
        level_ends=LEVEL_ENDS,
    )
    if "max_slope" in lift:
        # Levelling the ends steepens the profile between: scale it back to the target.
        slope = np.abs(np.diff(pts[:, 2])) / np.linalg.norm(np.diff(pts, axis=0), axis=1)
        pts[:, 2] = height + (pts[:, 2] - height) * min(1.0, lift["max_slope"] / slope.max())
    kwargs: dict[str, Any] = {"control_points": tuple(map(tuple, pts)), "name": name}
    kwargs.update(overrides)
    return RailSpec(**kwargs)


def sample(
    family: str,
    difficulty: str | float = "medium",
    random_state: int | np.random.Generator | None = None,
    usable: Callable[[RailSpec], str | None] | None = None,
    max_tries: int = 100,
    **overrides: Any,
) -> RailSpec:
    """Draw a feasible rail of a family at a difficulty.

    Args:
        family: one of :data:`FAMILIES`.
        difficulty: a level of :data:`LEVELS` or a number in [0, 1].
        random_state: None, an int seed or a ``numpy.random.Generator``; the only source
            of randomness. An int names the rail ``"family:difficulty:seed"`` and seeds a
            stream of its own per family.
        usable: ``spec -> None`` if the rail is usable, else a reason; candidates it
            refuses are redrawn. None checks the geometry only.
        max_tries: candidates drawn before giving up.
        **overrides: RailSpec fields set on every candidate (radii, lead_length, name).

    Returns:
        The first candidate that :class:`Rail` builds and ``usable`` accepts.

    Raises:
        InvalidParameterError: an unknown family, a bad difficulty or max_tries.
        SceneError: no usable rail within ``max_tries`` draws (with the last reason).
    """
    if family not in FAMILIES:
        raise InvalidParameterError(f"family must be one of {list(FAMILIES)!r}, got {family!r}")
    d = difficulty_value(difficulty)
    max_tries = check_scalar(max_tries, "max_tries", numbers.Integral, min_val=1)
    validate_params({"usable": usable}, {"usable": [None, "callable"]})
    level = difficulty if isinstance(difficulty, str) else f"{d:g}"
    if isinstance(random_state, numbers.Integral) and not isinstance(random_state, bool):
        seed = check_scalar(random_state, "random_state", numbers.Integral, min_val=0)
        name = f"{family}:{level}:{seed}"
        # One stream per family, so that one seed names unrelated rails in each family.
        stream = np.random.SeedSequence(seed, spawn_key=(FAMILIES.index(family),))
        rng = np.random.default_rng(stream)
    else:
        name = f"{family}:{level}"
        rng = check_random_state(random_state)
    last = "none drawn"
    for _ in range(max_tries):
        try:
            spec = _candidate(family, d, rng, name, overrides)
            r_min = Rail(spec).summary["min_bend_radius"]
        except SceneError as exc:  # e.g. the loop crosses itself: draw again
            last = str(exc)
            continue
        if r_min < spec.ring_core_radius:  # the families never bend tighter than the ring
            last = f"a bend of radius {r_min * 1e3:.2f} mm is tighter than the ring's core radius"
            continue
        reason = usable(spec) if usable is not None else None
        if reason is None:
            return spec
        last = reason
    raise SceneError(
        f"no usable {family!r} rail at difficulty {difficulty!r} in max_tries={max_tries} "
        f"draws; last problem: {last}"
    )
