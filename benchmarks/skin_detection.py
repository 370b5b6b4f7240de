"""How well the skin-colour models find the hands of the accuracy benchmark's actors.

Run from the repository root::

    python -m benchmarks.skin_detection [--clips walk sit wave cmu-walk two-people]
        [--variants 0 1 2] [--every 10] [--config tracker.toml]

Renders every ``--every``-th frame of the benchmark's clips (``fieldtrack bench accuracy``,
the same seeds and actors) with the synthetic renderer, whose label image says which link
of which person every pixel shows, and runs each skin model (the config's ``[skin]``
section with ``model = "ycrcb"`` and ``model = "hsv"``) inside the true silhouette, with
the observer's rule that a blob larger than ``observe.skin_max_blob_fraction`` of the
silhouette is dropped. Per clip and model it prints:

- ``blobs``: blobs kept, and how many lie on a hand, on the head (the face, or the hair)
  and elsewhere (clothes, shoes): a blob's link is the one the labels give within 2 px of
  its centroid;
- ``hands``: the visible hands (20 px or more of a hand in a view) that a kept blob lies on;
- ``dropped``: blobs larger than the observer's limit (a skin-coloured shirt joins the
  face and the hands into one such blob).

The CMU clip is skipped, with a note, without ``../shared/data/cmu-mocap``.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np

from tracker_core.body import DEFAULT_SKELETON as SK
from tracker_core.segmentation.skin import detect_skin, skin_blobs
from tracker_core.synth.raster import link_of_label, person_of_label
from tracker_core.synth.writer import SynthScene
from tracker_core.tracking import TrackerConfig, load_tracker_config
from workbench.commands.bench import CLIP_FRAMES, CMU_BVH, MOTIONS, synth_config

MODELS = ("ycrcb", "hsv")
HAND_MIN_PX = 20
"""A hand counts as visible in a view when the labels show at least this many of its pixels."""
NEAR_PX = 2
"""A blob lies on the links the labels show within this many pixels of its centroid."""


def _counts() -> dict[str, int]:
    return dict(blobs=0, on_hand=0, on_head=0, elsewhere=0, dropped=0, hands=0, found=0)


def evaluate(scene: SynthScene, config: TrackerConfig, every: int) -> dict[str, dict[str, int]]:
    """Per skin model, the counts of the module docstring over ``scene``'s sampled frames."""
    hands = (SK.link_index("r_hand"), SK.link_index("l_hand"))
    head = SK.link_index("head")
    out = {m: _counts() for m in MODELS}
    for f in range(0, scene.n_frames, every):
        for view in scene.render(f):
            link, person = link_of_label(view.labels), person_of_label(view.labels)
            silhouette = person >= 0
            largest = config.observe.skin_max_blob_fraction * int(silhouette.sum())
            visible = [(p, h) for p in np.unique(person[silhouette]) for h in hands
                       if int(((person == p) & (link == h)).sum()) >= HAND_MIN_PX]
            for model in MODELS:
                skin = replace(config.skin, model=model)
                blobs = skin_blobs(detect_skin(view.image, skin, mask=silhouette), skin.min_blob_area_px)
                c = out[model]
                c["hands"] += len(visible)
                found = set()
                for b in blobs:
                    if b.area > largest:
                        c["dropped"] += 1
                        continue
                    u, v = (int(round(x)) for x in b.centroid)
                    win = np.s_[max(v - NEAR_PX, 0):v + NEAR_PX + 1, max(u - NEAR_PX, 0):u + NEAR_PX + 1]
                    links, persons = link[win], person[win]
                    c["blobs"] += 1
                    on = {(int(p), int(h)) for p, h in zip(persons.ravel(), links.ravel()) if h in hands}
                    if on:
                        c["on_hand"] += 1
                        found |= on
                    elif (links == head).any():
                        c["on_head"] += 1
                    else:
                        c["elsewhere"] += 1
                c["found"] += len(found & set(visible))
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--clips", nargs="+", default=[m.name for m in MOTIONS],
                   choices=[m.name for m in MOTIONS])
    p.add_argument("--variants", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--every", type=int, default=10, help="render every k-th frame (default 10)")
    p.add_argument("--config", type=Path, default=None, help="tracker TOML (its [skin] and [observe])")
    args = p.parse_args(argv)
    config = load_tracker_config(args.config) if args.config else TrackerConfig()
    print(f"{'clip':<16} {'model':<6} {'blobs':>5} {'hand':>5} {'head':>5} {'else':>5} "
          f"{'dropped':>7}  hands found")
    for motion in MOTIONS:
        if motion.name not in args.clips:
            continue
        if motion.name == "cmu-walk" and not CMU_BVH.is_file():
            print(f"{motion.name:<16} skipped: {CMU_BVH} is absent")
            continue
        for k in args.variants:
            m = motion.with_variant(k)
            scene = SynthScene.from_config(synth_config(m, CLIP_FRAMES))
            for model, c in evaluate(scene, config, args.every).items():
                name = m.name + (f" v{k}" if k else "")
                print(f"{name:<16} {model:<6} {c['blobs']:>5} {c['on_hand']:>5} {c['on_head']:>5} "
                      f"{c['elsewhere']:>5} {c['dropped']:>7}  {c['found']}/{c['hands']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
