#!/usr/bin/env python3
"""How much light each scene loses to a path-depth limit: the image mean at `--max-depth 16`
(bpm-render's default) against `--max-depth 1000`, for the photon and path integrators.

    python3 cpp_host/bench/quality/depth_loss.py [--scene NAME ...] [--width 128]

Both depths run with the same seed, so the paths agree up to the shorter limit and the
difference of the means is the light carried by the longer paths alone, with little noise.
Needs only numpy (no Mitsuba).
"""
import argparse
import os
import shlex
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.abspath(os.path.join(HERE, "..", "..", ".."))
sys.path.insert(0, HERE)

SCENES = ["cornell_box", "room", "light_guide", "cornell_fog", "fog_caustic", "caustic_glass"]


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scene", action="append", help="scene names (default: every shipped scene)")
    p.add_argument("--width", type=int, default=128, help="image width; the height keeps the camera's aspect")
    p.add_argument("--photon-phases", type=int, default=16)
    p.add_argument("--path-phases", type=int, default=64)
    p.add_argument("--depths", default="16,1000")
    p.add_argument("--threads", type=int, default=0)
    p.add_argument("--bpm-render", default=os.path.join(REPO, "build", "cpp_host", "bpm-render"))
    p.add_argument("--out", default=os.path.join(REPO, "build", "quality", "depth_loss"))
    args = p.parse_args()
    import mitsuba_scene as ms
    os.makedirs(args.out, exist_ok=True)
    depths = [int(d) for d in args.depths.split(",")]
    lines = ["| scene | integrator | " + " | ".join(f"mean, depth {d}" for d in depths) +
             f" | lost at depth {depths[0]} |", "|---|---|" + "---|" * (len(depths) + 1)]
    for name in args.scene or SCENES:
        obj = os.path.join(REPO, "cpp_host", "scenes", name + ".obj")
        w0, h0 = ms.parse_camera(obj[:-4] + ".camera")["resolution"]
        w, h = args.width, max(1, round(args.width * h0 / w0))
        for integ, phases in (("photon", args.photon_phases), ("path", args.path_phases)):
            means = []
            for d in depths:
                pfm = os.path.join(args.out, f"{name}_{integ}_d{d}.pfm")
                cmd = [args.bpm_render, obj, "-o", pfm[:-4] + ".png", "--hdr", pfm, "-q",
                       "--width", str(w), "--height", str(h), "--integrator", integ,
                       "--phases", str(phases), "--max-depth", str(d), "--seed", "7",
                       "--threads", str(args.threads)]
                subprocess.run(cmd, check=True)
                means.append(float(ms.read_pfm(pfm).mean()))
            loss = 1.0 - means[0] / means[-1]
            lines.append(f"| {name} ({w}x{h}) | {integ}, {phases} phases | " +
                         " | ".join(f"{m:.5f}" for m in means) + f" | {loss * 100:.2f}% |")
            print(lines[-1], flush=True)
    with open(os.path.join(args.out, "depth_loss.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
