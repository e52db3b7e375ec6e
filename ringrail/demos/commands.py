"""``ringrail collect``, ``info``, ``export`` and ``import`` subcommands.

Heavy imports (Gymnasium env, MuJoCo) happen inside the handlers only.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from ringrail._cli_types import float_range, nonnegative_int, output_file
from ringrail.demos.presets import FAILURE_MODES, OPERATOR_PRESETS
from ringrail.errors import InvalidParameterError

__all__ = ["register", "format_summary"]


def register(subparsers: Any) -> None:
    """Add the ``collect`` and ``info`` subcommands to ``subparsers``."""
    p = subparsers.add_parser(
        "collect",
        help="record scripted teleoperated demonstrations to an HDF5 file",
        description="Drive the PSM along the rail with a scripted noisy teleoperator and "
        "save the demonstrations, with per-step contact labels, to HDF5.",
    )
    p.add_argument(
        "--operator",
        choices=sorted(OPERATOR_PRESETS),
        default="study",
        help="teleoperator preset (default: study)",
    )
    p.add_argument("--n", type=int, default=5, help="number of demonstrations (default: 5)")
    p.add_argument("--seed", type=int, default=0, help="seed of the whole collection (default: 0)")
    p.add_argument("--out", required=True, help="output .h5 file")
    p.add_argument(
        "--max-steps",
        type=int,
        default=None,
        help="time limit per demonstration in control steps "
        "(default: 2x the operator's nominal traversal time + 1 s)",
    )
    p.add_argument(
        "--rail-seed",
        type=nonnegative_int,
        default=None,
        help="use RailSpec.random(random_state=RAIL_SEED) instead of the default rail",
    )
    p.add_argument(
        "--disturbance-target",
        choices=("command", "instrument"),
        default=None,
        help="override where disturbance pulses act (default: the preset's)",
    )
    p.add_argument(
        "--failure-modes",
        nargs="+",
        choices=sorted(FAILURE_MODES),
        default=(),
        metavar="MODE",
        help=f"failure modes added to the preset: {', '.join(sorted(FAILURE_MODES))}",
    )
    p.add_argument(
        "--labels",
        choices=("physics", "camera"),
        default="physics",
        help="label model: physics (default) or camera (also stores the observed label)",
    )
    p.add_argument(
        "--label-fps",
        type=float_range(0.0, 1e4, low_inclusive=False),
        default=30.0,
        help="camera frame rate, frames/s (default: 30)",
    )
    p.add_argument(
        "--label-latency",
        type=float_range(0.0, 60.0),
        default=0.1,
        help="camera detection latency, s (default: 0.1)",
    )
    p.add_argument(
        "--label-miss-rate",
        type=float_range(0.0, 1.0),
        default=0.0,
        help="probability that a frame with the LED lit is reported unlit",
    )
    p.add_argument(
        "--label-false-alarm-rate",
        type=float_range(0.0, 1.0),
        default=0.0,
        help="probability that a frame with the LED unlit is reported lit",
    )
    p.set_defaults(func=_collect)

    q = subparsers.add_parser(
        "info",
        help="summarise a demonstration file",
        description="Print a summary of an HDF5 demonstration file.",
    )
    q.add_argument("file", help="an .h5 file written by 'ringrail collect' or save_demos")
    q.add_argument("--json", action="store_true", help="print the summary as JSON")
    q.add_argument(
        "--plot",
        metavar="PNG",
        default=None,
        type=output_file,
        help="also draw the demonstrations over the wire and their clearance to PNG",
    )
    q.set_defaults(func=_info)

    e = subparsers.add_parser(
        "export",
        help="convert a demonstration file to another format (Minari)",
        description="Replay every demonstration of an HDF5 file through the env that recorded "
        "it and write a local Minari dataset (under MINARI_DATASETS_PATH) with "
        "observations, actions, rewards, terminations, truncations and the "
        "per-step contact label in infos. Needs: pip install 'ringrail[minari]'.",
    )
    e.add_argument("file", help="an .h5 file written by 'ringrail collect' or save_demos")
    e.add_argument("--format", choices=("minari",), default="minari", help="target format")
    e.add_argument("--dataset-id", required=True, help="Minari id, e.g. ringrail/study-v0")
    e.add_argument("--author", default=None, help="author stored in the dataset")
    e.set_defaults(func=_export)

    m = subparsers.add_parser(
        "import",
        help="convert a dataset exported by 'ringrail export' back to HDF5",
        description="Read a local Minari dataset written by 'ringrail export' (nothing is "
        "downloaded) and save it as a ringrail HDF5 demonstration file.",
    )
    m.add_argument("dataset_id", help="local Minari dataset id, e.g. ringrail/study-v0")
    m.add_argument("--format", choices=("minari",), default="minari", help="source format")
    m.add_argument("--out", required=True, help="output .h5 file")
    m.set_defaults(func=_import)


def _positive(value: int | None, name: str) -> None:
    if value is not None and value < 1:
        raise InvalidParameterError(f"{name} must be >= 1, got {value!r}")


def _check_out(out: str) -> None:
    """Refuse an unusable ``--out`` before minutes of collection, not after."""
    path = Path(out)
    if path.is_dir():
        raise InvalidParameterError(f"--out must be a file, not a directory: {out!r}")
    if not path.parent.is_dir():
        raise FileNotFoundError(f"--out {out!r}: directory {str(path.parent)!r} does not exist")


def _collect(args: argparse.Namespace) -> int:
    _positive(args.n, "--n")
    _positive(args.max_steps, "--max-steps")
    if args.seed < 0:
        raise InvalidParameterError(f"--seed must be >= 0, got {args.seed!r}")
    _check_out(args.out)

    import gymnasium as gym

    import ringrail  # noqa: F401  (registers the env id)
    from ringrail.demos.collect import collect_demos
    from ringrail.demos.io import save_demos
    from ringrail.demos.teleop import ScriptedTeleoperator

    kwargs: dict[str, Any] = {"action_mode": "pose"}
    if args.rail_seed is not None:
        from ringrail.geometry import RailSpec

        kwargs["rail"] = RailSpec.random(random_state=args.rail_seed)
    overrides = {}
    if args.disturbance_target is not None:
        overrides["disturbance_target"] = args.disturbance_target
    operator = ScriptedTeleoperator.from_preset(
        args.operator, random_state=args.seed, failure_modes=tuple(args.failure_modes), **overrides
    )
    labels: dict[str, Any] = {"model": args.labels}
    if args.labels == "camera":
        labels.update(
            fps=args.label_fps,
            latency=args.label_latency,
            miss_rate=args.label_miss_rate,
            false_alarm_rate=args.label_false_alarm_rate,
        )
    if args.max_steps is not None:
        env = gym.make("ringrail/RingRail-v0", max_episode_steps=args.max_steps, **kwargs)
    else:
        # Default time limit: the operator's nominal traversal time with slack, which
        # needs the env's rail and control period, so the env is built twice.
        probe = gym.make("ringrail/RingRail-v0", **kwargs)
        budget = operator.suggested_steps(probe.unwrapped.rail, probe.unwrapped.dt)
        probe.close()
        env = gym.make("ringrail/RingRail-v0", max_episode_steps=budget, **kwargs)
    try:
        demo_set = collect_demos(
            env, operator, args.n, seed=args.seed, progress=True, labels=labels
        )
    finally:
        env.close()
    path = save_demos(demo_set, args.out)
    print(f"wrote {path}")
    print(format_summary(demo_set.summary(), demo_set.meta))
    return 0


def format_summary(summary: dict[str, Any], meta: dict[str, Any]) -> str:
    """Human-readable text of :meth:`DemoSet.summary` and the set's provenance."""
    lengths = summary["lengths"]
    op = meta.get("operator", {})
    lines = [
        f"demonstrations : {summary['n_demos']}",
        f"operator       : {op.get('name', '?')}   seed: {meta.get('seed', '?')}   "
        f"env: {meta.get('env_id', '?')}   ringrail {meta.get('ringrail_version', '?')}",
    ]
    if lengths:
        durations = summary["durations"]
        lines += [
            f"lengths (steps): {' '.join(str(n) for n in lengths)}  (min {min(lengths)}, max "
            f"{max(lengths)})",
            f"durations (s)  : {' '.join(f'{d:.2f}' for d in durations)}",
        ]
    mc = summary["min_clearance"]
    lines += [
        f"failed         : {summary['n_failed']} of {summary['n_demos']} (any contact)",
        f"reached the end: {summary['n_completed']} of {summary['n_demos']}",
        f"contact steps  : {100 * summary['contact_fraction']:.2f} % of all steps",
        f"min clearance  : {'n/a' if math.isnan(mc) else f'{1000 * mc:.3f} mm'}",
    ]
    return "\n".join(lines)


def _info(args: argparse.Namespace) -> int:
    from ringrail.demos.io import load_demos

    demo_set = load_demos(args.file)
    summary = demo_set.summary()
    if args.json:
        out = dict(summary)
        if math.isnan(out["min_clearance"]):
            out["min_clearance"] = None
        out["operator"] = demo_set.meta.get("operator", {}).get("name")
        out["seed"] = demo_set.meta.get("seed")
        print(json.dumps(out, indent=2))
    else:
        print(format_summary(summary, demo_set.meta))
    if args.plot:
        from ringrail.demos.plot import plot_demos

        plot_demos(demo_set, out=args.plot)
        if not args.json:
            print(f"wrote {args.plot}")
    return 0


def _export(args: argparse.Namespace) -> int:
    from ringrail.demos.io import load_demos
    from ringrail.demos.minari_io import export_minari

    dataset = export_minari(load_demos(args.file), args.dataset_id, author=args.author)
    print(
        f"wrote Minari dataset {args.dataset_id!r}: {dataset.total_episodes} episodes, "
        f"{dataset.total_steps} steps"
    )
    return 0


def _import(args: argparse.Namespace) -> int:
    from ringrail.demos.io import save_demos
    from ringrail.demos.minari_io import import_minari

    demo_set = import_minari(args.dataset_id)
    path = save_demos(demo_set, args.out)
    print(f"wrote {path}")
    print(format_summary(demo_set.summary(), demo_set.meta))
    return 0
