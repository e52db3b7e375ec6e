"""``ringrail study2d``: the study's 2-D sine/cosine simulation over many seeds."""

from __future__ import annotations

import argparse
import json
from typing import Any

from ringrail._cli_types import output_dir
from ringrail.errors import InvalidParameterError


def _kwargs(text: str) -> dict[str, Any]:
    """Parse ``--proposed-kwargs '{"alpha3": 0}'`` style JSON objects."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise argparse.ArgumentTypeError(f"not a JSON object: {text!r} ({exc})") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"not a JSON object: {text!r}")
    return value


def _scenario_fields(fields: dict[str, Any] | None) -> dict[str, Any]:
    """JSON lists -> tuples for the (low, high) fields of ScenarioConfig."""
    out = dict(fields or {})
    for key in ("pattern", "n_steps", "n_failed"):
        if key in out:
            raise InvalidParameterError(
                f"--scenario cannot set {key!r}; use --patterns, --n-steps or --n-failed"
            )
    for key, value in out.items():
        if isinstance(value, list):
            out[key] = tuple(value)
    return out


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``study2d`` subcommand."""
    p = subparsers.add_parser(
        "study2d",
        help="2-D sine/cosine study with failed demos (the study's Fig. 3 and RMSE table)",
        description=(
            "Generate the sine and cosine scenarios (six demos, some leaving the safety band), "
            "fit gmm (all demos), tlfsd and proposed with their defaults, and write the figure, "
            "table.md/results.json (study-like seed and mean ± std over seeds), "
            "sensitivity.md/json (1..6 failed demos) and ablation.md/json (proposed cost terms)."
        ),
    )
    p.add_argument("--seeds", type=int, default=20, help="number of seeds (default 20)")
    p.add_argument("--first-seed", type=int, default=0, help="first seed (default 0)")
    p.add_argument("--out", type=output_dir, required=True, help="output directory")
    p.add_argument(
        "--patterns", nargs="+", default=["sine", "cosine"], help="subset of: sine cosine"
    )
    p.add_argument(
        "--methods", nargs="+", default=["gmm", "tlfsd", "proposed"], help="learner names"
    )
    p.add_argument(
        "--n-steps", type=int, default=200, help="steps per demo and reproduction (default 200)"
    )
    p.add_argument(
        "--n-failed", type=int, default=3, help="failed demos of six in the main table (default 3)"
    )
    p.add_argument(
        "--study-seed",
        type=int,
        default=0,
        help="seed of the figure and study-like table (default 0)",
    )
    p.add_argument(
        "--sensitivity-seeds",
        type=int,
        default=None,
        help="seeds of the failed-demo sweep (default --seeds)",
    )
    p.add_argument(
        "--ablation-seeds", type=int, default=None, help="seeds of the ablation (default --seeds)"
    )
    p.add_argument("--no-sensitivity", action="store_true", help="skip the failed-demo sweep")
    p.add_argument("--no-ablation", action="store_true", help="skip the ablation")
    p.add_argument(
        "--fast",
        action="store_true",
        help="quick look: n_steps 100 and at most 3 seeds for the sweep and the ablation",
    )
    from ringrail.eval.commands import run_options

    run_options(p)
    p.add_argument(
        "--resume", action="store_true", help="keep the finished cells of an interrupted run"
    )
    for m in ("gmm", "tlfsd", "proposed"):
        p.add_argument(
            f"--{m}-kwargs",
            type=_kwargs,
            default=None,
            metavar="JSON",
            help=f"constructor kwargs of {m!r} as a JSON object (default: its own defaults)",
        )
    p.add_argument(
        "--scenario",
        type=_kwargs,
        default=None,
        metavar="JSON",
        help="ScenarioConfig fields to change for both patterns, e.g. "
        '\'{"band": 0.1, "failure_direction": "in"}\'',
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar (as --no-progress)")
    p.set_defaults(func=_handle)


def _handle(args: argparse.Namespace) -> int:
    from ringrail.eval.study2d import StudyConfig, run_study

    learner_kwargs = {
        m: getattr(args, f"{m}_kwargs")
        for m in ("gmm", "tlfsd", "proposed")
        if getattr(args, f"{m}_kwargs")
    }
    n_steps, sens_seeds, abl_seeds = args.n_steps, args.sensitivity_seeds, args.ablation_seeds
    if args.fast:
        n_steps = min(n_steps, 100)
        sens_seeds = min(sens_seeds or args.seeds, 3)
        abl_seeds = min(abl_seeds or args.seeds, 3)
    config = StudyConfig(
        seeds=args.seeds,
        first_seed=args.first_seed,
        patterns=tuple(args.patterns),
        methods=tuple(args.methods),
        n_steps=n_steps,
        n_failed=args.n_failed,
        study_seed=args.study_seed,
        learner_kwargs=learner_kwargs,
        sensitivity=not args.no_sensitivity,
        sensitivity_seeds=sens_seeds,
        ablation=not args.no_ablation,
        ablation_seeds=abl_seeds,
        scenario=_scenario_fields(args.scenario),
    )
    from ringrail.eval.commands import _run_kwargs

    kw = _run_kwargs(args)
    kw["progress"] = kw["progress"] and not args.quiet
    out = run_study(config, args.out, resume=args.resume, **kw)
    from ringrail.eval.study2d_report import results_markdown

    print(results_markdown(out["results"]))
    for path in out["files"]:
        print(f"wrote {path}")
    return 0
