#!/usr/bin/env python3
"""The bias of bpm flag sets at a fixed number of phases, against run.py's Mitsuba reference.

    python3 cpp_host/bench/quality/bias.py --scene light_guide --width 128 --height 96 \\
        --phases 100 --set "r 2=--max-depth 1000" --set "r 1=--max-depth 1000 --radius-scale 1"

Each set is rendered twice with different seeds; the table gives the error of the image mean
and of each region of a 4 x 3 grid (image / reference - 1), and, from the two seeds, the
standard error of that mean, so that bias can be told from noise. The reference is the one
run.py caches (made here if missing, with --ref-spp samples per pixel).
"""
import argparse
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import run  # noqa: E402


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    run.tool_arguments(p, phases=100)
    p.add_argument("--set", action="append", required=True, metavar="LABEL=FLAGS")
    args = p.parse_args()
    _, r, scene, ref, outdir = run.tool_setup(args, "bias")
    import numpy as np
    import mitsuba_scene as ms
    h, w = ref.shape[:2]
    regions = [sl for _, _, _, sl in run.regions(h, w)]
    lines = [f"### Bias after {args.phases} phases: {scene.name}, {scene.width} x {scene.height}", "",
             f"Image / reference - 1, mean of two seeds (+- standard error from the two). Reference: "
             f"Mitsuba 3, {2 * (args.ref_spp // 2)} spp, mean {ref.mean():.4f}. Regions: 4 columns x 3 "
             "rows, left to right, top to bottom; those darker than 5% of the mean are left out of the "
             "worst.", "",
             "| set | flags | CPU s | mean error | worst region | RMSE | regions |", "|---|---|---|---|---|---|---|"]
    for label, flags in run.parse_sets(args.set):
        imgs, cpu = [], 0.0
        for seed in (31, 32):
            path = os.path.join(outdir, f"{label.replace(' ', '_')}_seed{seed}.pfm")
            c, _, _ = r.bpm_run(scene, flags, path, phases=args.phases, seed=seed)
            cpu += c
            imgs.append(ms.read_pfm(path).astype(np.float64))
        img = 0.5 * (imgs[0] + imgs[1])
        def err(sl):
            e = [im[sl].mean() / ref[sl].mean() - 1 for im in imgs]
            return 0.5 * (e[0] + e[1]), 0.5 * abs(e[0] - e[1])
        me, mse = err((slice(None), slice(None)))
        regs = [err(sl) for sl in regions]
        bright = [ref[sl].mean() >= 0.05 * ref.mean() for sl in regions]
        worst = max((e for e, b in zip(regs, bright) if b), key=lambda e: abs(e[0]))
        rmse = float(np.sqrt(np.mean((img - ref) ** 2)))
        lines.append(f"| {label} | `{flags}` | {cpu:.0f} | {me * 100:+.2f}% +- {mse * 100:.2f} | "
                     f"{worst[0] * 100:+.1f}% +- {worst[1] * 100:.1f} | {rmse:.4f} | " +
                     " ".join(f"{e * 100:+.0f}" for e, _ in regs) + " |")
        print(lines[-1], flush=True)
    run.write_report(outdir, "bias.md", lines)


if __name__ == "__main__":
    main()
