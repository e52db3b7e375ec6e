"""``ringrail render``: an off-screen video of the PSM carrying the ring along the rail."""

from __future__ import annotations

import argparse

from ringrail._cli_types import float_range, nonnegative_int, output_file_with_suffix


def register(subparsers) -> None:
    """Add the ``render`` subcommand to the ``ringrail`` command line."""
    p = subparsers.add_parser(
        "render",
        help="render an off-screen video of the PSM guiding the ring along the rail centreline",
        description="Render the PSM carrying the ring along the rail's centreline (threaded poses "
        "from the geometry, tracked through IK) to an MP4 file, headless.",
    )
    p.add_argument(
        "--out",
        required=True,
        type=output_file_with_suffix(".mp4"),
        help="output video file (.mp4)",
    )
    p.add_argument("--camera", default="overhead", choices=["overhead", "oblique"])
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.add_argument(
        "--seconds",
        type=float_range(0, 600, low_inclusive=False),
        default=20.0,
        help="duration of the traversal (s; 20 s is 1.6 cm/s on the default rail, at most 600)",
    )
    p.add_argument("--seed", type=nonnegative_int, default=0, help="reset seed (start noise)")
    p.add_argument(
        "--rail-seed",
        type=nonnegative_int,
        default=None,
        help="use RailSpec.random(rail_seed) instead of the default rail",
    )
    p.add_argument("--quality", default="fast", choices=["fast", "high"])
    p.set_defaults(func=_render)


def _render(args: argparse.Namespace) -> int:
    from ringrail.envs.render_video import render_centreline_video

    summary = render_centreline_video(
        args.out,
        camera=args.camera,
        width=args.width,
        height=args.height,
        seconds=args.seconds,
        seed=args.seed,
        rail_seed=args.rail_seed,
        render_quality=args.quality,
    )
    print(
        f"wrote {summary['out']}: {summary['frames']} frames at {summary['fps']} fps, "
        f"{summary['contact_steps']} contact steps, "
        f"min clearance {summary['min_clearance'] * 1e3:.2f} mm, "
        f"final progress {summary['progress']:.3f}"
    )
    return 0
