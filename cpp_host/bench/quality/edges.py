#!/usr/bin/env python3
"""The bias of bpm's photon image at geometric edges, against run.py's Mitsuba reference.

    python3 cpp_host/bench/quality/edges.py --scene cornell_box --width 128 --height 128 \\
        --ref-spp 16384 --phases 1024

Edge pixels are those whose Mitsuba shading normals (an `aov` render, 256 samples per pixel)
do not all agree: the mean normal of a pixel that sees two surfaces is shorter than 1. The
table gives, for the pixels within 0, 1 and 2 of an edge pixel and for the others, the error of
their mean (image / reference - 1), averaged over two seeds, with a standard error from the
two. The reference is the one run.py caches (made here if missing).
"""
import argparse
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import run  # noqa: E402


def edge_mask(mi, ms, scene, args, np):
    """Pixels whose shading normals disagree (an aov render through the benchmark's scene)."""
    cache = os.path.join(args.out, "mitsuba_meshes", scene.name)
    d = ms.scene_dict(scene.obj, scene.camera, scene.width, scene.height, cache,
                      {"type": "aov", "aovs": "nn:sh_normal"})
    img = np.array(mi.render(mi.load_dict(d), spp=256), dtype=np.float64)
    length = np.linalg.norm(img[..., :3], axis=2)
    return length < 0.98


def dilate(mask, np):
    out = mask.copy()
    out[1:] |= mask[:-1]
    out[:-1] |= mask[1:]
    out[:, 1:] |= mask[:, :-1]
    out[:, :-1] |= mask[:, 1:]
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    run.tool_arguments(p, phases=1024)
    p.add_argument("--flags", default="", help="bpm-render flags (default: none, the defaults)")
    args = p.parse_args()
    mi, r, scene, ref, outdir = run.tool_setup(args, "edges")
    import numpy as np
    import mitsuba_scene as ms
    rings = [edge_mask(mi, ms, scene, args, np)]
    for _ in range(2):
        rings.append(dilate(rings[-1], np))
    imgs, cpu = [], 0.0
    for seed in (41, 42):
        path = os.path.join(outdir, f"seed{seed}.pfm")
        c, _, _ = r.bpm_run(scene, args.flags, path, phases=args.phases, seed=seed)
        cpu += c
        imgs.append(ms.read_pfm(path).astype(np.float64))
    sets = [(f"within {k} of an edge", m) for k, m in enumerate(rings)] + [("the rest", ~rings[-1])]
    lines = [f"### Bias at edges after {args.phases} phases: {scene.name}, {scene.width} x {scene.height}", "",
             f"bpm-render `{args.flags or '(defaults)'}`, two seeds, {cpu:.0f} CPU s in all. Reference: "
             f"Mitsuba 3, {2 * (args.ref_spp // 2)} spp, mean {ref.mean():.4f}. Edge pixels: those "
             "whose mean shading normal over 256 samples is shorter than 0.98.", "",
             "| pixels | count | error of their mean |", "|---|---|---|"]
    for label, m in sets:
        e = [im[m].mean() / ref[m].mean() - 1 for im in imgs]
        lines.append(f"| {label} | {int(m.sum())} | {50 * (e[0] + e[1]):+.2f}% +- {50 * abs(e[0] - e[1]):.2f} |")
    run.write_report(outdir, "edges.md", lines)


if __name__ == "__main__":
    main()
