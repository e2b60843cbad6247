#!/usr/bin/env python3
"""Per-pixel variance of bpm's path tracer and Mitsuba 3's at equal samples per pixel.

    python3 cpp_host/bench/quality/variance.py --scene light_guide --width 128 --height 96 \\
        --spp 64 --runs 8 [--bpm-flags "--max-depth 1000"] [--bpm-render PATH]

Renders `runs` independent images of `spp` samples per pixel with each renderer (bpm:
`--integrator path --spp 1 --phases SPP`, a different seed per run; Mitsuba: its `path`
integrator without a depth limit). The variance of one sample in a pixel is estimated as
`spp` times the variance of that pixel across the runs. Prints the mean of that variance over
the pixels (of the channel mean), its ratio, the image means, the brightest pixel of a single
run, and how much of the variance sits in the brightest 1% of pixels. Uses the virtual
environment of run.py.
"""
import argparse
import os
import shlex
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import run  # noqa: E402


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scene", required=True)
    p.add_argument("--width", type=int, default=0)
    p.add_argument("--height", type=int, default=0)
    p.add_argument("--spp", type=int, default=64, help="samples per pixel of each run (default 64)")
    p.add_argument("--runs", type=int, default=8, help="independent runs per renderer (default 8)")
    p.add_argument("--bpm-flags", default="--max-depth 1000",
                   help="extra bpm-render flags (default '--max-depth 1000')")
    p.add_argument("--bpm-render", default=os.path.join(run.REPO, "build", "cpp_host", "bpm-render"))
    p.add_argument("--label", default="bpm path", help="name of the bpm build in the output")
    p.add_argument("--threads", type=int, default=os.cpu_count())
    p.add_argument("--variant", default="auto")
    p.add_argument("--out", default=os.path.join(run.REPO, "build", "quality", "variance"))
    p.add_argument("--venv", default=os.path.join(run.REPO, "build", "quality-venv"))
    p.add_argument("--skip-mitsuba", action="store_true", help="reuse the Mitsuba runs in OUT")
    args = p.parse_args()
    run.ensure_venv(os.path.abspath(args.venv))
    _, args.variant = run.setup_mitsuba(args.variant, args.threads)
    import numpy as np
    import mitsuba_scene as ms
    args.max_lanes = 1 << 22
    args.out = os.path.abspath(args.out)
    os.makedirs(args.out, exist_ok=True)
    r = run.Runner(args)
    scene = run.Scene(args.scene, args.width, args.height)
    tag = f"{scene.name}_{scene.width}x{scene.height}_spp{args.spp}"
    sets = {}
    bpm, cpu = [], {}
    cpu[args.label] = 0.0
    for k in range(args.runs):
        path = os.path.join(args.out, f"{tag}_bpm_{k}.pfm")
        c, _, _ = r.bpm_run(scene, "--integrator path --spp 1 " + args.bpm_flags, path,
                            phases=args.spp, seed=101 + k)
        cpu[args.label] += c
        bpm.append(ms.read_pfm(path).astype(np.float64))
    sets[args.label] = np.stack(bpm)
    mit = []
    cpu["Mitsuba 3 path"] = float("nan")
    for k in range(args.runs):
        path = os.path.join(args.out, f"{tag}_mitsuba_{k}.npy")
        if not (args.skip_mitsuba and os.path.exists(path)):
            c, _, _ = r.mitsuba_run(scene, args.spp, 201 + k, path, -1)
            cpu["Mitsuba 3 path"] = c if k == 0 else cpu["Mitsuba 3 path"] + c
        mit.append(np.load(path).astype(np.float64))
    sets["Mitsuba 3 path"] = np.stack(mit)
    var = {}
    print(f"{scene.name} {scene.width}x{scene.height}, {args.runs} runs of {args.spp} spp; bpm flags: "
          f"{shlex.join(shlex.split(args.bpm_flags))}")
    for name, imgs in sets.items():
        lum = imgs.mean(axis=3)                   # (runs, H, W)
        v = args.spp * lum.var(axis=0, ddof=1)    # variance of one sample, per pixel
        var[name] = v
        top = np.sort(v.ravel())[::-1]
        share = top[: max(1, top.size // 100)].sum() / top.sum()
        print(f"  {name:<16} mean {imgs.mean():.4f}  per-sample variance, pixel mean {v.mean():.4f}  "
              f"median {np.median(v):.4f}  brightest pixel of one run {imgs.max(axis=(1, 2, 3)).mean():.2f}"
              f"  top 1% of pixels hold {share * 100:.0f}% of the variance"
              f"  CPU s of the runs {cpu[name]:.1f} (Mitsuba's include its start-up)")
    names = list(var)
    a, b = var[names[0]], var[names[1]]
    lit = (a > 0) | (b > 0)
    print(f"  variance ratio {names[0]} / {names[1]}: {a.mean() / b.mean():.2f} (pixel mean), "
          f"{np.median(a[lit]) / max(np.median(b[lit]), 1e-30):.2f} (median over pixels with variance)")


if __name__ == "__main__":
    main()
