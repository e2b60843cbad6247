#!/usr/bin/env python3
"""Where a set of bpm images departs from run.py's Mitsuba reference, region by region.

    python3 cpp_host/bench/quality/regions.py --scene light_guide --width 128 --height 96 \\
        --ref-spp 262144 --breakdown c3r0 lg_31.pfm lg_32.pfm lg_33.pfm

For the 4 x 3 grid of regions (as bias.py and run.py use), the error of each region's mean
(image / reference - 1), averaged over the images given (renders of the same settings with
different seeds) with its standard error, each image's error, and how much the reference's
two halves differ there (about twice its own noise). With --breakdown REGION, also each
pixel column's and row's share of that region's error (points of the region's error), to
find the few pixels a region's bias comes from. The reference is the one run.py caches
(made here if missing, with --ref-spp samples per pixel).
"""
import argparse
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import run  # noqa: E402


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    run.tool_arguments(p, phases=0)
    p.add_argument("--breakdown", action="append", default=[], metavar="REGION")
    p.add_argument("images", nargs="+", help="PFM images rendered by bpm-render")
    args = p.parse_args()
    _, _, scene, ref, halves = run.tool_reference(args)
    import numpy as np
    import mitsuba_scene as ms
    lum = lambda a: a[..., :3].mean(-1)  # noqa: E731
    ref_l, halves_l = lum(ref), [lum(x) for x in halves]
    imgs = [lum(ms.read_pfm(path).astype(np.float64)) for path in args.images]
    h, w = ref_l.shape
    regions = [(name, *sl) for name, _, _, sl in run.regions(h, w)] + [("image", slice(None), slice(None))]
    print(f"### Regions: {scene.name}, {w} x {h}, {len(imgs)} images against {2 * (args.ref_spp // 2)} spp")
    print()
    print("| region | error | per image | the reference's halves differ by | region mean / image mean |")
    print("|---|---|---|---|---|")
    for name, ys, xs in regions:
        e = np.array([im[ys, xs].mean() / ref_l[ys, xs].mean() - 1 for im in imgs])
        se = e.std(ddof=1) / np.sqrt(len(e)) if len(e) > 1 else float("nan")
        d = halves_l[0][ys, xs].mean() / halves_l[1][ys, xs].mean() - 1
        print(f"| {name} | {e.mean() * 100:+.2f}% +- {se * 100:.2f} | " + " ".join(f"{x * 100:+.1f}" for x in e) +
              f" | {d * 100:+.2f}% | {ref_l[ys, xs].mean() / ref_l.mean():.2f} |")
    mean_img = np.mean(imgs, axis=0)
    for name in args.breakdown:
        found = [r for r in regions if r[0] == name]
        if not found:
            sys.exit(f"regions: no region {name}")
        _, ys, xs = found[0]
        diff, total = mean_img[ys, xs] - ref_l[ys, xs], ref_l[ys, xs].sum()
        x0, y0 = xs.start or 0, ys.start or 0
        print()
        print(f"{name}: {diff.sum() / total * 100:+.2f}% of its mean; the columns and rows that carry "
              "at least 0.2 points of it:")
        for axis, label, first in ((0, "column", x0), (1, "row", y0)):
            share = diff.sum(axis=axis) / total * 100
            print("  " + label + "s: " + (", ".join(f"{first + k}: {s:+.2f}" for k, s in enumerate(share)
                                                   if abs(s) >= 0.2) or "none"))


if __name__ == "__main__":
    main()
