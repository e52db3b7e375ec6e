"""``ringrail rails``: sample rails of a family, draw a contact sheet, write their specs."""

from __future__ import annotations

import argparse

from ringrail._cli_types import int_range, nonnegative_int, output_dir, positive_int

FAMILY_CHOICES = ("planar", "omega", "tight", "spatial", "all")


def register(subparsers) -> None:
    """Add the ``rails`` subcommand to the ``ringrail`` command line."""
    p = subparsers.add_parser(
        "rails",
        help="sample rails of a family and difficulty: contact sheet PNG + JSON of their "
        "specs and properties",
        description="Sample N rails named FAMILY:DIFFICULTY:SEED (seeds first..first+N-1), "
        "each one "
        "usable by the PSM, and write DIR/rails.png (plan coloured by height over the height "
        "profile) and DIR/rails.json (each rail's spec, which gym.make(rail=...) and "
        "RailSpec.from_dict accept, and its measured properties).",
    )
    p.add_argument(
        "--family", default="all", choices=FAMILY_CHOICES, help="rail family (default all)"
    )
    p.add_argument(
        "--difficulty",
        default="medium",
        help="easy, medium, hard or a number in [0, 1] (default medium)",
    )
    p.add_argument("--n", type=int_range(1, 200), default=4, help="rails per family (default 4)")
    p.add_argument(
        "--first-seed", type=nonnegative_int, default=0, help="first rail seed (default 0)"
    )
    p.add_argument(
        "--columns", type=positive_int, default=4, help="panels per row of the contact sheet"
    )
    p.add_argument(
        "--out", type=output_dir, required=True, help="output directory (created if missing)"
    )
    p.set_defaults(func=_rails)


def _rails(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    from ringrail import __version__
    from ringrail._atomic import atomic_path, atomic_write_text
    from ringrail.geometry import FAMILIES, Rail, as_rail_spec
    from ringrail.geometry.families import difficulty_value

    level = args.difficulty
    try:
        value: str | float = float(level)
    except ValueError:
        value = level
    difficulty_value(value, "--difficulty")  # refused here, before any rail is drawn
    out = Path(args.out)
    from ringrail.envs.reach import check_reach  # imports MuJoCo: only once arguments are good

    families = FAMILIES if args.family == "all" else (args.family,)
    rails, captions, records = [], [], []
    for fam in families:
        for seed in range(args.first_seed, args.first_seed + args.n):
            spec = as_rail_spec(f"{fam}:{level}:{seed}", "--family/--difficulty")
            rail = Rail(spec)
            reach = check_reach(rail)
            s = rail.summary
            props = {
                "length_m": s["length"],
                "min_bend_radius_m": s["min_bend_radius"],
                "narrowest_passage_gap_m": None
                if s["narrowest_gap"] == float("inf")
                else s["narrowest_gap"],
                "min_threaded_clearance_m": s["min_threaded_clearance"],
                "max_slope": s["max_slope"],
                "max_tilt_deg": s["max_tilt_deg"],
                "total_twist_deg": s["total_twist_deg"],
                "height_range_m": s["height_range"],
                "reachability_margin": reach.margin,
                "limiting_joint": reach.limiting_joint,
                "min_rcm_depth_m": reach.min_rcm_depth,
            }
            records.append({"name": spec.name, "spec": spec.to_dict(), "properties": props})
            rails.append(rail)
            gap = props["narrowest_passage_gap_m"]
            captions.append(
                f"{spec.name}\nL {s['length'] * 1e3:.0f} mm, "
                f"R_min {s['min_bend_radius'] * 1e3:.1f} mm, "
                f"gap {'-' if gap is None else f'{gap * 1e3:.1f} mm'}\n"
                f"tilt {s['max_tilt_deg']:.0f} deg, reach margin {reach.margin:.1f}"
            )
            print(
                f"{spec.name:24s} length {s['length'] * 1e3:6.1f} mm  min bend radius "
                f"{s['min_bend_radius'] * 1e3:5.1f} mm  narrowest passage "
                f"{'   -   ' if gap is None else f'{gap * 1e3:5.1f} mm'}  centred clearance "
                f"{s['min_threaded_clearance'] * 1e3:4.2f} mm  tilt {s['max_tilt_deg']:4.1f} deg  "
                f"reach margin {reach.margin:5.2f} ({reach.limiting_joint})"
            )
    from ringrail.geometry.plot import contact_sheet

    fig = contact_sheet(rails, captions, columns=args.columns)
    png = out / "rails.png"
    with atomic_path(png) as tmp:
        fig.savefig(tmp, dpi=110)
    doc = {
        "ringrail_version": __version__,
        "family": args.family,
        "difficulty": level,
        "first_seed": args.first_seed,
        "n": args.n,
        "units": "SI (metres, degrees where named); reachability_margin in units of the joint "
        "margins of ringrail.envs.reach (>= 1: usable)",
        "rails": records,
    }
    atomic_write_text(out / "rails.json", json.dumps(doc, indent=1) + "\n")
    print(f"wrote {png} and {out / 'rails.json'} ({len(records)} rails)")
    return 0
