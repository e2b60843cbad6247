#!/usr/bin/env python3
"""RMSE after a fixed number of phases over several seeds, for bpm-render builds or flag sets.

    python3 cpp_host/bench/quality/seeds.py --scene cornell_box --width 128 --height 128 \\
        --ref-spp 16384 --phases 400 --seeds 11,12,13,14 \\
        --build "before=/tmp/bpm-render-old" --build "now=build/cpp_host/bpm-render"

At equal phases the runs differ only in their seeds, so the mean RMSE over seeds and its
standard error tell two choices apart where a single run at equal time cannot (a photon
image's early error moves by tens of percent from seed to seed). Every build (LABEL=PATH,
default: --bpm-render) renders every flag set (--set LABEL=FLAGS, default: the defaults)
with every seed, against run.py's cached reference.
"""
import argparse
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import run  # noqa: E402


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    run.tool_arguments(p, phases=400)
    p.add_argument("--seeds", default="11,12,13,14")
    p.add_argument("--build", action="append", default=[], metavar="LABEL=PATH")
    p.add_argument("--set", action="append", default=[], metavar="LABEL=FLAGS")
    args = p.parse_args()
    builds = run.parse_sets(args.build) or [("bpm-render", args.bpm_render)]
    sets = run.parse_sets(args.set) or [("defaults", "")]
    seeds = [int(s) for s in args.seeds.split(",")]
    _, r, scene, ref, outdir = run.tool_setup(args, "seeds")
    import numpy as np
    import mitsuba_scene as ms
    lines = [f"### RMSE after {args.phases} phases over seeds {args.seeds}: {scene.name}, "
             f"{scene.width} x {scene.height}", "",
             f"Reference: Mitsuba 3, {2 * (args.ref_spp // 2)} spp, mean {ref.mean():.4f}.", "",
             "| build | set | CPU s per run | RMSE, mean over seeds | +- | per seed |",
             "|---|---|---|---|---|---|"]
    for blabel, path in builds:
        r.bpm = os.path.abspath(path)
        for slabel, flags in sets:
            errs, cpu = [], 0.0
            for seed in seeds:
                out = os.path.join(outdir, f"{blabel}_{slabel}_seed{seed}.pfm".replace(" ", "_"))
                c, _, _ = r.bpm_run(scene, flags, out, phases=args.phases, seed=seed)
                cpu += c
                img = ms.read_pfm(out).astype(np.float64)
                errs.append(float(np.sqrt(np.mean((img - ref) ** 2))))
            e = np.array(errs)
            se = e.std(ddof=1) / np.sqrt(len(e)) if len(e) > 1 else 0.0
            lines.append(f"| {blabel} | {slabel} `{flags}` | {cpu / len(seeds):.1f} | {e.mean():.5f} | "
                         f"{se:.5f} | {', '.join(f'{x:.4f}' for x in e)} |")
            print(lines[-1], flush=True)
    run.write_report(outdir, "seeds.md", lines)


if __name__ == "__main__":
    main()
