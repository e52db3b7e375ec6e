"""``ringrail evaluate``, ``sweep``, ``tune`` and ``report``.

Heavy imports happen inside the handlers, so that ``ringrail --version`` stays fast.
"""

from __future__ import annotations

import argparse

from ringrail._cli_types import existing_file, nonnegative_int, output_dir, positive_int
from ringrail.errors import InvalidParameterError

__all__ = ["register"]

_DEFAULT_LEARNERS = ("gmm", "tlfsd", "proposed")
_DEFAULT_SEEDS = 20  # mirrors ringrail.eval.evaluate.DEFAULT_SEEDS without importing it


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected WIDTHxHEIGHT such as 480x360, got {text!r}"
        ) from None
    if w < 16 or h < 16:
        raise argparse.ArgumentTypeError(f"video size must be at least 16x16, got {text!r}")
    return w, h


def _common(p: argparse.ArgumentParser, default_out: str) -> None:
    p.add_argument(
        "--seeds",
        type=positive_int,
        default=_DEFAULT_SEEDS,
        help=f"number of seeds (default {_DEFAULT_SEEDS}; docs/evaluation.md uses 40)",
    )
    p.add_argument(
        "--first-seed",
        type=nonnegative_int,
        default=0,
        help="seeds are first..first+N-1 (default 0)",
    )
    run_options(p)
    p.add_argument(
        "--out",
        type=output_dir,
        default=default_out,
        help=f"output directory (default {default_out})",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="keep the finished tasks of an interrupted (or earlier) run in --out; run only the "
        "rest",
    )
    p.add_argument(
        "--learners",
        nargs="+",
        default=list(_DEFAULT_LEARNERS),
        metavar="NAME",
        help="learners to compare (default: gmm tlfsd proposed)",
    )
    p.add_argument(
        "--operator",
        default="study",
        help="teleoperator preset for the demonstrations (default study: 5 perturbed demos)",
    )
    p.add_argument(
        "--n-demos", type=positive_int, default=5, help="demonstrations per seed (default 5)"
    )
    p.add_argument(
        "--learner-kwargs",
        default=None,
        metavar="JSON",
        help='hyper-parameters per learner, e.g. \'{"gmm": {"n_components": 40}}\'',
    )
    rail = p.add_mutually_exclusive_group()
    rail.add_argument(
        "--rail",
        default=None,
        metavar="RAIL",
        help="the rail: 'default', a family name FAMILY:DIFFICULTY:SEED (e.g. spatial:hard:7; "
        "see docs/rails.md) or a rail JSON file (RailSpec.to_dict() form)",
    )
    rail.add_argument(
        "--rail-seed",
        type=nonnegative_int,
        default=None,
        metavar="N",
        help="shorthand for --rail planar:medium:N (the same rail as RailSpec.random(N))",
    )
    p.add_argument(
        "--end-tolerance",
        type=float,
        default=3.0,
        metavar="MM",
        help="the ring must come within this distance (mm) of the rail's end to reach it "
        "(default 3)",
    )
    p.add_argument(
        "--completion",
        type=float,
        default=None,
        metavar="FRACTION",
        help="progress fraction counting as the rail's end, instead of --end-tolerance",
    )


def run_options(p: argparse.ArgumentParser) -> None:
    """``--jobs``, ``--backend``, ``--address`` and ``--progress``: how tasks are executed."""
    p.add_argument(
        "--jobs",
        type=positive_int,
        default=None,
        help="local worker processes (default: every usable core)",
    )
    p.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="local process pool (default) or Ray (pip install 'ringrail[ray]')",
    )
    p.add_argument(
        "--address",
        default=None,
        metavar="ADDR",
        help="with --backend ray: join this Ray cluster (e.g. auto, host:6379, "
        "ray://host:10001); default: start a local Ray instance",
    )
    p.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="one progress bar over all tasks (default on)",
    )


def _run_kwargs(args) -> dict:
    if args.address is not None and args.backend != "ray":
        raise InvalidParameterError(f"--address {args.address!r} needs --backend ray")
    return {
        "jobs": args.jobs,
        "backend": args.backend,
        "address": args.address,
        "progress": args.progress,
    }


def register(subparsers) -> None:
    """Add ``evaluate`` and ``sweep`` to the ``ringrail`` command."""
    p = subparsers.add_parser(
        "evaluate",
        help="fit the learners on demonstrations and score their rollouts on the PSM",
        description="For each seed: collect demonstrations (or load --demos), fit every learner, "
        "execute its "
        "reproduction on the simulated PSM and score it. Writes results.json, results.csv, "
        "report.md, figures and videos into --out.",
    )
    _common(p, "runs/evaluate")
    p.add_argument(
        "--demos",
        type=existing_file,
        default=None,
        metavar="FILE",
        help="use this demonstration file (HDF5) for every seed instead of collecting",
    )
    p.add_argument(
        "--video",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="render MP4 videos of the first seed (default on)",
    )
    p.add_argument(
        "--video-size",
        type=_size,
        default=(480, 360),
        metavar="WxH",
        help="video size (default 480x360)",
    )
    p.add_argument(
        "--frame-stride",
        type=positive_int,
        default=2,
        help="render every k-th control step (default 2)",
    )
    p.add_argument(
        "--figures", action=argparse.BooleanOptionalAction, default=True, help="write figures"
    )
    p.add_argument(
        "--sweep", action="store_true", help="run the scenario sweep instead (as `ringrail sweep`)"
    )
    p.set_defaults(func=_evaluate)

    s = subparsers.add_parser(
        "sweep",
        help="evaluate demo mixes 0/5..5/5 failed and every teleoperator preset; one table",
        description="Scenario sweep: demonstration sets with 0..n failed demonstrations "
        "(collected from --operator, "
        "see docs/evaluation.md for how the mixes are assembled) and each teleoperator preset.",
    )
    _common(s, "runs/sweep")
    s.add_argument(
        "--mixes",
        nargs="+",
        type=nonnegative_int,
        default=None,
        metavar="K",
        help="numbers of failed demonstrations to sweep (default 0..n)",
    )
    s.add_argument(
        "--operators",
        nargs="*",
        default=None,
        metavar="PRESET",
        help="teleoperator presets to sweep (default: all; give none to skip)",
    )
    s.add_argument(
        "--grid",
        default=None,
        metavar="FILE",
        help="TOML grid of scenarios (rails, operators, mixes, learner settings, seeds) instead "
        "of the default mixes and operators; see docs/evaluation.md",
    )
    s.set_defaults(func=_sweep)

    t = subparsers.add_parser(
        "tune",
        help="grid-search a learner's hyper-parameters on development seeds; write the best as "
        "JSON",
        description="Evaluates every combination of LEARNER's hyper-parameters listed in the "
        "[tune] table of --grid (e.g. n_components = [10, 20]) on the development seeds "
        "(through the same runner as sweep), ranks them by success rate (ties: higher mean "
        "minimum clearance) and writes {LEARNER: best settings} to --best, usable with "
        "--learner-kwargs.",
    )
    t.add_argument("learner", metavar="LEARNER", help="the learner to tune (e.g. gmm)")
    t.add_argument(
        "--grid",
        required=True,
        metavar="FILE",
        help="TOML file whose [tune] table lists LEARNER's hyper-parameters to search",
    )
    t.add_argument(
        "--dev-seeds",
        required=True,
        metavar="A:B",
        type=_seed_range,
        help="development seeds A..B-1 (must lie in 0..999)",
    )
    t.add_argument(
        "--out", type=output_dir, default="runs/tune", help="output directory (default runs/tune)"
    )
    t.add_argument(
        "--best",
        default=None,
        metavar="FILE",
        help="where to write the best settings (default OUT/best.json)",
    )
    t.add_argument(
        "--resume", action="store_true", help="keep finished tasks of an interrupted run"
    )
    run_options(t)
    t.set_defaults(func=_tune)

    r = subparsers.add_parser(
        "report",
        help="rebuild tables, figures and report.md/html of a run from its stored results",
        description="Reads DIR/run.json and DIR/tasks/ (written by evaluate, sweep, tune or "
        "study2d) and "
        "writes the run's tables, figures and reports again, without running anything.",
    )
    r.add_argument("dir", help="a run's output directory (or its .NAME.partial staging directory)")
    r.set_defaults(func=_report)


def _seed_range(text: str) -> range:
    try:
        a, b = (int(v) for v in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected A:B such as 0:20, got {text!r}") from None
    if not 0 <= a < b:
        raise argparse.ArgumentTypeError(f"expected 0 <= A < B, got {text!r}")
    return range(a, b)


def _learner_kwargs(text: str | None, learners) -> dict:
    import json

    if not text:
        return {}
    try:
        learner_kwargs = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InvalidParameterError(f"--learner-kwargs {text!r} is not valid JSON: {exc}") from None
    if not isinstance(learner_kwargs, dict) or not all(
        isinstance(v, dict) for v in learner_kwargs.values()
    ):
        raise InvalidParameterError(
            f"--learner-kwargs must map learner names to objects, got {text!r}"
        )
    unknown = sorted(set(learner_kwargs) - set(learners))
    if unknown:
        raise InvalidParameterError(f"--learner-kwargs names learners not evaluated: {unknown!r}")
    return learner_kwargs


def _base_config(args):
    from ringrail.eval.evaluate import EvalConfig

    # Checked here so that the message names the option and its unit, not the config field.
    if args.completion is not None and not 0.0 < args.completion <= 1.0:
        raise InvalidParameterError(
            f"--completion must be a progress fraction in (0, 1], got {args.completion!r}"
        )
    if not 0.0 <= args.end_tolerance < 100.0:
        raise InvalidParameterError(
            f"--end-tolerance must be in [0, 100) mm, got {args.end_tolerance!r}"
        )
    rail = None
    if args.rail is not None or args.rail_seed is not None:
        from ringrail.geometry import as_rail_spec

        if args.rail is not None:
            rail = as_rail_spec(args.rail, "--rail").to_dict()
        else:
            rail = as_rail_spec(f"planar:medium:{args.rail_seed}", "--rail-seed").to_dict()
    from ringrail.demos import OPERATOR_PRESETS

    if args.operator not in OPERATOR_PRESETS:
        raise InvalidParameterError(
            f"--operator must be one of {sorted(OPERATOR_PRESETS)!r}, got {args.operator!r}"
        )
    from ringrail.learners import available_learners

    known = list(available_learners())
    for name in args.learners:
        if name not in known:
            raise InvalidParameterError(
                f"--learners: unknown learner {name!r}; available: {known!r}"
            )
    kw = dict(
        learners=tuple(args.learners),
        learner_kwargs=_learner_kwargs(args.learner_kwargs, args.learners),
        operator=args.operator,
        n_demos=args.n_demos,
        rail=rail,
        completion_threshold=args.completion,
        end_tolerance=args.end_tolerance / 1e3,
    )
    if getattr(args, "video_size", None):
        kw.update(
            video_width=args.video_size[0],
            video_height=args.video_size[1],
            frame_stride=args.frame_stride,
        )
    if getattr(args, "demos", None):
        kw["demos"] = args.demos
    return EvalConfig(**kw)


def _evaluate(args) -> int:
    if args.sweep:
        args.mixes, args.operators = None, None
        if args.demos:
            raise InvalidParameterError(
                f"--sweep collects its own demonstrations; --demos {args.demos!r} cannot be used"
            )
        return _sweep(args)
    from ringrail.eval.evaluate import run_evaluation
    from ringrail.eval.report import format_rate

    config = _base_config(args)
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    results = run_evaluation(
        config,
        seeds,
        args.out,
        video=args.video,
        figures=args.figures,
        resume=args.resume,
        log=print,
        **_run_kwargs(args),
    )
    for name, s in results["summary"].items():
        extra = f"  ({s['errors']} errors: {s.get('first_error')})" if s.get("errors") else ""
        print(f"{name:>10}: success {format_rate(s['success_rate'])}{extra}")
    print(f"report: {args.out}/report.md")
    return 0


def _sweep(args) -> int:
    from ringrail.eval.sweep import run_sweep

    config = _base_config(args)
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    scenarios = None
    if getattr(args, "grid", None):
        from ringrail.eval.grid import load_grid

        if args.mixes is not None or args.operators is not None:
            raise InvalidParameterError(
                "--grid describes the scenarios; do not combine it with --mixes/--operators"
            )
        grid = load_grid(args.grid, config)
        config, scenarios = grid.base, grid.scenarios
        seeds = grid.seeds if grid.seeds is not None else seeds
    elif args.mixes is not None:
        bad = [k for k in args.mixes if k > args.n_demos]
        if bad:
            raise InvalidParameterError(
                f"--mixes must be at most --n-demos={args.n_demos}, got {bad!r}"
            )
    out = run_sweep(
        config,
        seeds,
        args.out,
        mixes=args.mixes,
        operators=args.operators,
        scenarios=scenarios,
        resume=args.resume,
        log=print,
        **_run_kwargs(args),
    )
    print(out["table"])
    return 0


def _tune(args) -> int:
    from ringrail.eval.evaluate import EvalConfig
    from ringrail.eval.grid import load_tune_grid
    from ringrail.eval.tune import run_tune
    from ringrail.learners import available_learners

    known = list(available_learners())
    if args.learner not in known:
        raise InvalidParameterError(
            f"LEARNER: unknown learner {args.learner!r}; available: {known!r}"
        )
    base = EvalConfig(learners=(args.learner,))
    space, base = load_tune_grid(args.grid, args.learner, base)
    best = run_tune(
        base,
        args.learner,
        space,
        list(args.dev_seeds),
        args.out,
        best_path=args.best,
        resume=args.resume,
        log=print,
        **_run_kwargs(args),
    )
    print(
        f"best {args.learner} settings: {best['settings']} (success {best['success_rate']:.2f}); "
        f"written to {best['path']}"
    )
    return 0


def _report(args) -> int:
    from ringrail.eval.rebuild import rebuild_report

    for line in rebuild_report(args.dir):
        print(line)
    return 0
