"""``fieldtrack synth OUT``: render a synthetic multi-view recording with ground truth."""

from __future__ import annotations

import argparse
from pathlib import Path

from tracker_core.errors import InputError
from tracker_core.synth import SynthConfig, synthesize

_DEFAULTS = SynthConfig()


def parse_size(text: str) -> tuple[int, int]:
    """``"640x480"`` -> (640, 480)."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size {text!r}: expected WIDTHxHEIGHT, e.g. 640x480") from None
    if w <= 0 or h <= 0:
        raise argparse.ArgumentTypeError(f"size {text!r}: expected positive width and height")
    return w, h


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("synth", help="render a synthetic recording with ground truth",
                       description=__doc__)
    p.add_argument("out", type=Path, help="output recording folder (must not exist or be empty)")
    p.add_argument("--motion", default=_DEFAULTS.motion,
                   help="walk | sit | wave | two-people | bvh:FILE (default: %(default)s)")
    p.add_argument("--cameras", type=int, default=_DEFAULTS.n_cameras, help="cameras on a ring (default: %(default)s)")
    p.add_argument("--size", type=parse_size, default=(_DEFAULTS.width, _DEFAULTS.height),
                   help="image size WxH (default: %(default)s)")
    p.add_argument("--frames", type=int, default=_DEFAULTS.n_frames, help="frame count (default: %(default)s)")
    p.add_argument("--fps", type=float, default=_DEFAULTS.fps, help="frame rate (default: %(default)s)")
    p.add_argument("--seed", type=int, default=_DEFAULTS.seed, help="random seed (default: %(default)s)")
    p.add_argument("--distortion", action="store_true", help="give the cameras lens distortion")
    p.add_argument("--noise", type=float, default=_DEFAULTS.noise_sigma,
                   help="sensor noise sigma, 8-bit levels (default: %(default)s)")
    p.add_argument("--overwrite", action="store_true", help="replace OUT if it exists")
    p.set_defaults(run=run)


def config_from_args(args: argparse.Namespace) -> SynthConfig:
    if args.cameras < 1:
        raise InputError("--cameras", None, f"{args.cameras}", "at least 1")
    if args.frames < 1:
        raise InputError("--frames", None, f"{args.frames}", "at least 1")
    if not args.fps > 0:
        raise InputError("--fps", None, f"{args.fps}", "a positive frame rate")
    return SynthConfig(
        motion=args.motion,
        n_cameras=args.cameras,
        width=args.size[0],
        height=args.size[1],
        n_frames=args.frames,
        fps=args.fps,
        seed=args.seed,
        distortion=args.distortion,
        noise_sigma=args.noise,
    )


def run(args: argparse.Namespace) -> int:
    summary = synthesize(args.out, config_from_args(args), overwrite=args.overwrite)
    print(
        f"wrote {summary.out_folder}: {summary.n_cameras} cameras x {summary.n_frames} frames, "
        f"{summary.n_persons} person(s)\n"
        f"  render {summary.seconds_render:.1f} s ({summary.render_seconds_per_frame * 1000:.0f} ms per "
        f"multi-view frame), encode {summary.seconds_encode:.1f} s, total {summary.seconds_total:.1f} s\n"
        f"  ground truth: {', '.join(str(p.relative_to(summary.out_folder)) for p in summary.trc)}"
    )
    return 0
