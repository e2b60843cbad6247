#!/usr/bin/env python3
"""Image quality per CPU second: bpm-render's integrators against a Mitsuba 3 reference.

    python3 cpp_host/bench/quality/run.py --scene light_guide --width 128 --height 96 \\
        --bpm-extra "photon, depth 1000=--max-depth 1000"

For each scene this script

1. converts the shipped OBJ + MTL + .camera into a Mitsuba 3 scene with bpm's material models
   (mitsuba_scene.py beside this file says how each one maps);
2. renders a high-spp Mitsuba path-traced reference, as two independent halves (different
   seeds), cached on disk with its parameters in the file name; the reference is their mean,
   and half the RMSE between the halves is the reference's own RMSE (its noise floor);
3. renders each bpm flag set and Mitsuba's path tracer at equal CPU seconds (user + sys of the
   child process, from os.wait4), at each budget, all with the same --threads. bpm's phases
   and Mitsuba's spp are chosen from a calibration per flag set (a fixed cost plus a cost per
   phase or per spp, from two short renders, refitted after every run), because on a shared
   machine a wall-clock budget (--bpm-time: bpm-render --time) buys very different CPU
   seconds from run to run. The table reports the CPU seconds each run really used;
4. writes, per scene, into OUT/<scene>_<W>x<H>/: results.csv, results.md (RMSE, relative RMSE,
   error of the image mean, worst region of a 4 x 3 grid, brightest pixel), error_vs_cpu.png
   (log-log RMSE against CPU seconds) and the images of the largest budget (PFM).

The first run makes a virtual environment (default build/quality-venv) with mitsuba, numpy and
matplotlib from PyPI, and re-runs itself inside it. Mitsuba's llvm_ad_rgb variant is used when
an LLVM 16+ shared library is installed (Debian 12: apt-get install libllvm19), else scalar_rgb.

`run.py --rewrite-tables OUT/<scene>_<W>x<H>` rewrites results.md and the plot from the CSV.

This is a benchmark, not a test: it takes minutes to hours and is not part of ctest or .ci/run.
"""
import argparse
import csv
import glob
import json
import math
import os
import re
import shlex
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.abspath(os.path.join(HERE, "..", "..", ".."))
SCENES = os.path.join(REPO, "cpp_host", "scenes")

DEFAULT_BPM_SETS = ["photon=", "bpm path=--integrator path"]


# ----------------------------------------------------------------------------------------
# Environment: the virtual environment and the Mitsuba variant

def find_libllvm():
    pats = ["/usr/lib/x86_64-linux-gnu/libLLVM-1[6-9].so", "/usr/lib/x86_64-linux-gnu/libLLVM.so.1[6-9]*",
            "/usr/lib/*/libLLVM-2[0-9].so", "/usr/lib/llvm-1[6-9]/lib/libLLVM*.so*",
            "/usr/lib/*/libLLVM-1[6-9].so"]
    for p in pats:
        hits = sorted(glob.glob(p))
        if hits:
            return hits[-1]
    return None


def ensure_venv(venv):
    """Re-runs this script inside `venv`, creating it (and installing the packages) if needed."""
    py = os.path.join(venv, "bin", "python")
    if os.path.abspath(sys.prefix) == os.path.abspath(venv):
        return
    if not os.path.exists(py):
        print(f"quality: creating the virtual environment {venv}", file=sys.stderr)
        subprocess.check_call([sys.executable, "-m", "venv", venv])
    probe = subprocess.run([py, "-c", "import mitsuba, numpy, matplotlib"], capture_output=True)
    if probe.returncode != 0:
        print("quality: installing mitsuba, numpy, matplotlib into the virtual environment",
              file=sys.stderr)
        subprocess.check_call([py, "-m", "pip", "install", "--quiet", "mitsuba", "numpy",
                               "matplotlib"])
    os.execv(py, [py] + sys.argv)


def setup_mitsuba(variant, threads):
    """Imports Mitsuba with `variant` ('auto': llvm_ad_rgb when LLVM is there) and `threads`."""
    if variant in ("auto", "llvm_ad_rgb"):
        lib = os.environ.get("DRJIT_LIBLLVM_PATH") or find_libllvm()
        if lib:
            os.environ["DRJIT_LIBLLVM_PATH"] = lib
        elif variant == "llvm_ad_rgb":
            sys.exit("quality: llvm_ad_rgb needs libLLVM 16 or newer (apt-get install libllvm19)")
        variant = "llvm_ad_rgb" if lib else "scalar_rgb"
    import mitsuba as mi
    import drjit as dr
    mi.set_variant(variant)
    dr.set_thread_count(threads)
    mi.set_log_level(mi.LogLevel.Warn)
    return mi, variant


# ----------------------------------------------------------------------------------------
# Child processes, measured in CPU seconds

def run_measured(cmd, env=None, cwd=None):
    """Runs `cmd`; returns (stdout, stderr, cpu seconds = user + sys, wall seconds)."""
    t0 = time.time()
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, cwd=cwd)
    # Read the pipes first (a full pipe would block the child), then reap it with wait4.
    out, err = p.stdout.read(), p.stderr.read()
    _, status, ru = os.wait4(p.pid, 0)
    p.returncode = os.waitstatus_to_exitcode(status)
    wall = time.time() - t0
    if p.returncode != 0:
        raise RuntimeError(f"{shlex.join(cmd)} failed ({p.returncode}):\n{err.decode()[-2000:]}")
    return out.decode(), err.decode(), ru.ru_utime + ru.ru_stime, wall


def tool_arguments(p, phases):
    """The options bias.py and edges.py share: the scene and size, the phases, the reference,
    the renderers and the folders."""
    p.add_argument("--scene", required=True)
    p.add_argument("--width", type=int, default=0)
    p.add_argument("--height", type=int, default=0)
    p.add_argument("--phases", type=int, default=phases)
    p.add_argument("--ref-spp", type=int, default=65536)
    p.add_argument("--ref-max-depth", type=int, default=-1)
    p.add_argument("--threads", type=int, default=os.cpu_count())
    p.add_argument("--variant", default="auto")
    p.add_argument("--bpm-render", default=os.path.join(REPO, "build", "cpp_host", "bpm-render"))
    p.add_argument("--out", default=os.path.join(REPO, "build", "quality"))
    p.add_argument("--venv", default=os.path.join(REPO, "build", "quality-venv"))


def tool_reference(args):
    """For the smaller tools: the environment, Mitsuba, a Runner, the scene, and its reference
    (made if missing) with its two halves."""
    ensure_venv(os.path.abspath(args.venv))
    mi, args.variant = setup_mitsuba(args.variant, args.threads)
    args.max_lanes = 1 << 22
    args.out = os.path.abspath(args.out)
    runner = Runner(args)
    scene = Scene(args.scene, args.width, args.height)
    ref, _, halves = reference(runner, scene, args)
    return mi, runner, scene, ref, halves


def tool_setup(args, folder):
    """For bias.py, edges.py and seeds.py: `tool_reference`, and the tool's output folder
    `folder` under the scene's."""
    mi, runner, scene, ref, _ = tool_reference(args)
    outdir = os.path.join(args.out, f"{scene.name}_{scene.width}x{scene.height}", folder)
    os.makedirs(outdir, exist_ok=True)
    return mi, runner, scene, ref, outdir


def mitsuba_worker(job_path):
    """Child mode: renders the job (a JSON file) and writes the image as .npy."""
    with open(job_path) as f:
        job = json.load(f)
    mi, variant = setup_mitsuba(job["variant"], job["threads"])
    import numpy as np
    sys.path.insert(0, HERE)
    import mitsuba_scene as ms
    integ = {"type": "path", "max_depth": int(job["max_depth"])}
    d = ms.scene_dict(job["obj"], job["camera"], job["width"], job["height"], job["cache"], integ)
    sampler = job.get("sampler", "independent")
    d["sensor"]["sampler"] = {"type": sampler}
    scene = mi.load_dict(d)
    spp, seed = int(job["spp"]), int(job["seed"])
    per_pass = max(1, min(spp, int(job["max_lanes"]) // (job["width"] * job["height"])))
    acc = None
    done, k = 0, 0
    while done < spp:
        n = min(per_pass, spp - done)
        if sampler != "independent":
            # Stratified samplers take square counts (others they round up, rendering more
            # samples than counted).
            n = math.isqrt(n) ** 2
        img = np.array(mi.render(scene, spp=n, seed=(seed * 7919 + k * 104729) % (1 << 31)), dtype=np.float64)
        acc = img * n if acc is None else acc + img * n
        done += n
        k += 1
    np.save(job["out"], (acc / spp).astype(np.float32))
    print(json.dumps({"variant": variant, "spp": spp, "passes": k}))


class Runner:
    def __init__(self, args):
        self.args = args
        self.bpm = args.bpm_render
        self.threads = args.threads
        self.cpu_share = 0.9   # CPU seconds per (wall second x thread) of the last bpm run
        self.sampler = getattr(args, "mitsuba_sampler", "independent")
        self.mi_fixed = None   # Mitsuba's calibration: cpu = fixed + per_spp * spp
        self.mi_per_spp = None
        self.bpm_cost = {}     # per bpm flag set: [fixed CPU s, CPU s per phase]

    def bpm_run(self, scene, flags, out_pfm, budget=None, phases=None, seed=1, extra=()):
        a = self.args
        cmd = [self.bpm, scene.obj, "-o", out_pfm[:-4] + ".png", "--hdr", out_pfm,
               "--width", str(scene.width), "--height", str(scene.height),
               "--threads", str(self.threads), "--seed", str(seed)]
        if budget is not None:
            wall = max(0.5, budget / (self.threads * self.cpu_share))
            cmd += ["--time", f"{wall:.3f}"]
        else:
            cmd += ["--phases", str(phases)]
        cmd += list(extra) + shlex.split(flags)
        out, err, cpu, wall_used = run_measured(cmd)
        m = re.search(r"phases\s+(\d+) in", out)
        n = int(m.group(1)) if m else -1
        if budget is not None and wall_used > 0:
            self.cpu_share = min(1.0, max(0.2, cpu / (wall_used * self.threads)))
        return cpu, wall_used, n

    def bpm_calibrate(self, scene, flags, tmp):
        """Fits cpu = fixed + per_phase * phases for one flag set from two short renders."""
        f = os.path.join(tmp, "calib.pfm")
        lo, hi = 1, 4
        c_lo, _, _ = self.bpm_run(scene, flags, f, phases=lo, seed=97)
        while True:
            c_hi, _, _ = self.bpm_run(scene, flags, f, phases=hi, seed=98)
            if c_hi - c_lo > 3.0 or hi >= 4096:
                break
            hi *= 4
        per = max(1e-4, (c_hi - c_lo) / (hi - lo))
        self.bpm_cost[flags] = [max(0.0, c_lo - per * lo), per]
        print(f"  bpm calibration '{flags}': {self.bpm_cost[flags][0]:.2f} CPU s fixed + "
              f"{per:.3f} CPU s per phase", file=sys.stderr)

    def bpm_budget_run(self, scene, flags, out_pfm, budget, seed):
        """A bpm render of about `budget` CPU seconds: --phases from the calibration (default),
        or --time (with --bpm-time)."""
        if self.args.bpm_time:
            return self.bpm_run(scene, flags, out_pfm, budget=budget, seed=seed)
        fixed, per = self.bpm_cost[flags]
        phases = max(1, int(round((budget - fixed) / per)))
        cpu, wall, n = self.bpm_run(scene, flags, out_pfm, phases=phases, seed=seed)
        if phases >= 4 and cpu > fixed:
            self.bpm_cost[flags][1] = 0.5 * per + 0.5 * (cpu - fixed) / phases
        return cpu, wall, n

    def mitsuba_run(self, scene, spp, seed, out_npy, max_depth, sampler="independent"):
        a = self.args
        job = {"variant": a.variant, "threads": self.threads, "obj": scene.obj, "sampler": sampler,
               "camera": scene.camera, "width": scene.width, "height": scene.height,
               "cache": os.path.join(a.out, "mitsuba_meshes", scene.name), "spp": spp,
               "seed": seed, "out": out_npy, "max_depth": max_depth, "max_lanes": a.max_lanes}
        job_path = out_npy + ".job.json"
        with open(job_path, "w") as f:
            json.dump(job, f)
        out, err, cpu, wall = run_measured([sys.executable, os.path.abspath(__file__),
                                            "--_mitsuba-job", job_path])
        os.remove(job_path)
        return cpu, wall, json.loads(out.strip().splitlines()[-1])

    def mitsuba_calibrate(self, scene, tmp):
        """Fits cpu = fixed + per_spp * spp from two small renders (after a warm-up that fills
        Dr.Jit's kernel cache)."""
        f = os.path.join(tmp, "calib.npy")
        self.mitsuba_run(scene, 1, 99, f, -1)
        lo, hi = 2, 2
        c_lo, _, _ = self.mitsuba_run(scene, lo, 98, f, -1, self.sampler)
        # Grow the second render until it costs a few seconds more than the first.
        while True:
            hi *= 4
            c_hi, _, _ = self.mitsuba_run(scene, hi, 97, f, -1, self.sampler)
            if c_hi - c_lo > 4.0 or hi >= 4096:
                break
        self.mi_per_spp = max(1e-6, (c_hi - c_lo) / (hi - lo))
        self.mi_fixed = max(0.0, c_lo - self.mi_per_spp * lo)
        os.remove(f)
        print(f"  mitsuba calibration: {self.mi_fixed:.2f} CPU s fixed + "
              f"{self.mi_per_spp * 1000:.2f} CPU ms per spp", file=sys.stderr)

    def mitsuba_spp_for(self, budget):
        return max(1, int(round((budget - self.mi_fixed) / self.mi_per_spp)))

    def mitsuba_update(self, spp, cpu):
        if spp >= 8 and cpu > self.mi_fixed:
            self.mi_per_spp = 0.5 * self.mi_per_spp + 0.5 * (cpu - self.mi_fixed) / spp


# ----------------------------------------------------------------------------------------
# Error measures

def regions(h, w, grid=(4, 3)):
    """The regions of an image of h x w pixels cut into `grid` (columns, rows), row by row from
    the top left: (name `c<column>r<row>`, column, row, (row slice, column slice))."""
    gx, gy = grid
    return [(f"c{i}r{j}", i, j, (slice(j * h // gy, (j + 1) * h // gy), slice(i * w // gx, (i + 1) * w // gx)))
            for j in range(gy) for i in range(gx)]


def metrics(img, ref, grid=(4, 3)):
    import numpy as np
    d = img.astype(np.float64) - ref
    rmse = float(np.sqrt(np.mean(d * d)))
    ref_mean = float(ref.mean())
    out = {"mean": float(img.mean()), "rmse": rmse, "rel_rmse": rmse / ref_mean,
           "mean_err": float(img.mean()) / ref_mean - 1.0, "max_pixel": float(img.max())}
    h, w = ref.shape[:2]
    worst, worst_at, errors = 0.0, "", []
    for name, _, _, sl in regions(h, w, grid):
        rm = float(ref[sl].mean())
        # Regions darker than 5% of the image mean are left out of the worst-region figure:
        # their relative error says little.
        e = float(img[sl].mean()) / rm - 1.0 if rm > 0 else 0.0
        errors.append(e)
        if rm >= 0.05 * ref_mean and abs(e) > abs(worst):
            worst, worst_at = e, name
    out["worst_region"] = worst
    out["worst_region_at"] = worst_at
    out["regions"] = errors
    return out


# ----------------------------------------------------------------------------------------

class Scene:
    def __init__(self, name, width, height, camera=None):
        self.obj = name if name.endswith(".obj") else os.path.join(SCENES, name + ".obj")
        self.obj = os.path.abspath(self.obj)
        self.name = os.path.basename(self.obj)[:-4]
        self.camera = os.path.abspath(camera) if camera else self.obj[:-4] + ".camera"
        sys.path.insert(0, HERE)
        import mitsuba_scene as ms
        res = ms.parse_camera(self.camera)["resolution"]
        self.width = width or res[0]
        self.height = height or res[1]


def reference(runner, scene, args):
    """The two cached halves of the reference and their mean."""
    import numpy as np
    refdir = os.path.join(args.out, "references")
    os.makedirs(refdir, exist_ok=True)
    half = max(1, args.ref_spp // 2)
    halves = []
    for k, seed in enumerate((1000001, 2000003)):
        path = os.path.join(refdir, f"{scene.name}_{scene.width}x{scene.height}_spp{half}"
                                    f"_depth{args.ref_max_depth}_{args.variant}_seed{seed}.npy")
        if not os.path.exists(path):
            print(f"  reference half {k + 1}/2: {half} spp -> {path}", file=sys.stderr)
            cpu, wall, _ = runner.mitsuba_run(scene, half, seed, path, args.ref_max_depth)
            print(f"    {cpu:.0f} CPU s, {wall:.0f} s", file=sys.stderr)
        halves.append(np.load(path).astype(np.float64))
    ref = 0.5 * (halves[0] + halves[1])
    floor = 0.5 * float(np.sqrt(np.mean((halves[0] - halves[1]) ** 2)))
    return ref, floor, halves


def write_report(outdir, name, lines):
    """Writes the Markdown `lines` (and a closing empty line) to OUTDIR/NAME and prints them."""
    text = "\n".join(lines + [""])
    with open(os.path.join(outdir, name), "w") as f:
        f.write(text)
    print(text)


def parse_sets(items):
    sets = []
    for it in items:
        if "=" not in it:
            sys.exit(f"quality: expected LABEL=FLAGS (or LABEL=PATH for a build), not '{it}'")
        label, flags = it.split("=", 1)
        sets.append((label.strip(), flags.strip()))
    return sets


def bench_scene(runner, scene, args):
    import numpy as np
    sys.path.insert(0, HERE)
    import mitsuba_scene as ms
    outdir = os.path.join(args.out, f"{scene.name}_{scene.width}x{scene.height}")
    tmp = os.path.join(outdir, "runs")
    os.makedirs(tmp, exist_ok=True)
    print(f"quality: {scene.name} at {scene.width}x{scene.height}", file=sys.stderr)
    ref, floor, _ = reference(runner, scene, args)
    ms.write_pfm(os.path.join(outdir, "reference.pfm"), ref)
    sets = parse_sets(args.bpm_set or DEFAULT_BPM_SETS) + parse_sets(args.bpm_extra)
    renderers = [("bpm " + l if not l.startswith("bpm") else l, f) for l, f in sets]
    if not args.no_mitsuba_pt:
        renderers.append(("Mitsuba 3 path", None))
        runner.mitsuba_calibrate(scene, tmp)
    if not args.bpm_time:
        for _, flags in renderers:
            if flags is not None:
                runner.bpm_calibrate(scene, flags, tmp)
    load0 = os.getloadavg()
    rows = []
    for bi, budget in enumerate(args.budgets):
        # Rotate the order per budget so that the machine's drift affects every renderer alike.
        order = renderers[bi % len(renderers):] + renderers[:bi % len(renderers)]
        for label, flags in order:
            slug = re.sub(r"[^a-z0-9]+", "_", label.lower()).strip("_")
            la = os.getloadavg()[0]
            if flags is None:
                spp = runner.mitsuba_spp_for(budget)
                path = os.path.join(tmp, f"{slug}_{budget:g}.npy")
                cpu, wall, _ = runner.mitsuba_run(scene, spp, args.seed + bi, path, -1,
                                                  args.mitsuba_sampler)
                runner.mitsuba_update(spp, cpu)
                img = np.load(path)
                work = f"{spp} spp"
            else:
                path = os.path.join(tmp, f"{slug}_{budget:g}.pfm")
                cpu, wall, n = runner.bpm_budget_run(scene, flags, path, budget, args.seed + bi)
                img = ms.read_pfm(path)
                work = f"{n} phases"
            m = metrics(img, ref)
            row = {"scene": scene.name, "size": f"{scene.width}x{scene.height}", "renderer": label,
                   "flags": flags if flags is not None else "path, max_depth -1",
                   "budget_cpu_s": budget, "cpu_s": round(cpu, 2), "wall_s": round(wall, 2),
                   "work": work, "load_avg_1min": round(la, 2)}
            row.update({k: v for k, v in m.items() if k != "regions"})
            row["regions"] = " ".join(f"{e:+.3f}" for e in m["regions"])
            rows.append(row)
            print(f"  {budget:>5g} s  {label:<28} {cpu:7.1f} CPU s  {work:>12}  RMSE {m['rmse']:.4f}"
                  f"  mean {m['mean_err'] * 100:+6.2f}%  worst region {m['worst_region'] * 100:+6.2f}%"
                  f"  (load {la:.2f})", file=sys.stderr)
        # The tables so far, after every budget, so that a stopped run keeps what it measured.
        write_outputs(outdir, rows, scene_meta(scene, args, ref, floor, load0))
    return rows, scene_meta(scene, args, ref, floor, load0)


def scene_meta(scene, args, ref, floor, load0):
    load1 = os.getloadavg()
    return {"scene": scene.name, "size": [scene.width, scene.height], "variant": args.variant,
            "threads": args.threads, "ref_spp": 2 * max(1, args.ref_spp // 2),
            "ref_max_depth": args.ref_max_depth, "ref_mean": float(ref.mean()),
            "ref_rmse_floor": floor, "load_avg_start": load0, "load_avg_end": load1,
            "budgets": args.budgets, "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
            "cpu": cpu_name(), "cores": os.cpu_count()}


def cpu_name():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown"


def write_outputs(outdir, rows, meta):
    keys = ["scene", "size", "renderer", "flags", "budget_cpu_s", "cpu_s", "wall_s", "work",
            "rmse", "rel_rmse", "mean", "mean_err", "worst_region", "worst_region_at", "max_pixel",
            "load_avg_1min", "regions"]
    with open(os.path.join(outdir, "results.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow({k: r[k] for k in keys})
    with open(os.path.join(outdir, "meta.json"), "w") as f:
        json.dump(meta, f, indent=1)
    labels = list(dict.fromkeys(r["renderer"] for r in rows))
    budgets = list(dict.fromkeys(r["budget_cpu_s"] for r in rows))
    md = [f"### {meta['scene']}, {meta['size'][0]} x {meta['size'][1]}", "",
          f"Reference: Mitsuba 3 `{meta['variant']}` path tracer, {meta['ref_spp']} spp, max depth "
          f"{meta['ref_max_depth']}; image mean {meta['ref_mean']:.4f}; its own RMSE (half the RMSE "
          f"between its two halves) {meta['ref_rmse_floor']:.4f}. {meta['threads']} threads on "
          f"{meta['cores']} cores ({meta['cpu']}); load average "
          f"{meta['load_avg_start'][0]:.2f} at the start, {meta['load_avg_end'][0]:.2f} at the end; "
          f"{meta['date']}.", "",
          "RMSE at equal CPU seconds (user + sys):", ""]

    def budget_table(cell):
        """A renderer-by-budget table of `cell(row)`, blank where a run is missing."""
        out = ["| renderer | " + " | ".join(f"{b:g} s" for b in budgets) + " |",
               "|---|" + "---|" * len(budgets)]
        for l in labels:
            cells = []
            for b in budgets:
                r = next((r for r in rows if r["renderer"] == l and r["budget_cpu_s"] == b), None)
                cells.append(cell(r) if r else "")
            out.append(f"| {l} | " + " | ".join(cells) + " |")
        return out

    floor = meta["ref_rmse_floor"]
    md += budget_table(lambda r: f"{r['rmse']:.4f}")
    md += ["", "The same less the reference's own noise, sqrt(RMSE^2 - floor^2) (the reference's "
           "noise is independent of each render's, so this estimates the render's own RMSE; it "
           "is unreliable where the two are close):", ""]
    md += budget_table(lambda r: f"{max(float(r['rmse']) ** 2 - floor ** 2, 0.0) ** 0.5:.4f}")
    md += ["", "Every run: CPU seconds used, work done, RMSE, RMSE over the reference's mean, error of "
           "the image mean, worst of the 4 x 3 regions (those brighter than 5% of the mean), "
           "brightest pixel, 1-minute load average at its start:", "",
           "| renderer | budget | CPU s | work | RMSE | rel. RMSE | mean error | worst region | max pixel | load |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        md.append(f"| {r['renderer']} | {r['budget_cpu_s']:g} | {r['cpu_s']:.1f} | {r['work']} | "
                  f"{r['rmse']:.4f} | {r['rel_rmse']:.3f} | {r['mean_err'] * 100:+.2f}% | "
                  f"{r['worst_region'] * 100:+.2f}% ({r['worst_region_at']}) | {r['max_pixel']:.2f} | "
                  f"{r['load_avg_1min']:.2f} |")
    md.append("")
    flags = {r["renderer"]: r["flags"] for r in rows}
    md += ["Flag sets: " + "; ".join(f"{l}: `{flags[l] or '(defaults)'}`" for l in labels), ""]
    with open(os.path.join(outdir, "results.md"), "w") as f:
        f.write("\n".join(md))
    plot(outdir, rows, meta, labels)


def rewrite_tables(outdir):
    """Rewrites results.md and the plot of `outdir` from its results.csv and meta.json."""
    with open(os.path.join(outdir, "meta.json")) as f:
        meta = json.load(f)
    with open(os.path.join(outdir, "results.csv")) as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        for k in ("budget_cpu_s", "cpu_s", "wall_s", "rmse", "rel_rmse", "mean", "mean_err",
                  "worst_region", "max_pixel", "load_avg_1min"):
            r[k] = float(r[k])
    write_outputs(outdir, rows, meta)


def plot(outdir, rows, meta, labels):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.4, 4.6), dpi=110)
    for l in labels:
        pts = sorted((r["cpu_s"], r["rmse"]) for r in rows if r["renderer"] == l)
        ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", label=l)
    ax.axhline(meta["ref_rmse_floor"], color="gray", ls="--", lw=1, label="reference's own RMSE")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("CPU seconds (user + sys)")
    ax.set_ylabel("RMSE against the reference")
    ax.set_title(f"{meta['scene']}, {meta['size'][0]} x {meta['size'][1]}")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(outdir, "error_vs_cpu.png"))
    plt.close(fig)


def verify(runner, scene, args):
    """bpm's path tracer (two seeds) against the Mitsuba reference: image mean and per region,
    with a noise estimate from the two halves of each."""
    import numpy as np
    sys.path.insert(0, HERE)
    import mitsuba_scene as ms
    ref, floor, halves = reference(runner, scene, args)
    outdir = os.path.join(args.out, f"{scene.name}_{scene.width}x{scene.height}")
    os.makedirs(outdir, exist_ok=True)
    imgs = []
    spp = 4
    phases = max(1, args.verify_spp // (2 * spp))
    for seed in (11, 12):
        path = os.path.join(outdir, f"verify_bpm_path_seed{seed}.pfm")
        cpu, wall, n = runner.bpm_run(scene, "--integrator path --max-depth 1000", path,
                                      phases=phases, seed=seed, extra=["--spp", str(spp)])
        imgs.append(ms.read_pfm(path).astype(np.float64))
        print(f"  bpm path seed {seed}: {phases * spp} spp, {cpu:.0f} CPU s", file=sys.stderr)
    bpm = 0.5 * (imgs[0] + imgs[1])
    lines = [f"### Conversion check: {scene.name}, {scene.width} x {scene.height}", "",
             f"bpm `--integrator path --max-depth 1000`, {2 * phases * spp} spp, against Mitsuba 3 "
             f"`{args.variant}` path, {2 * (args.ref_spp // 2)} spp. Differences are bpm / Mitsuba - 1; "
             "the noise column is the standard error of that difference, from the two "
             "independent halves of each image.", "",
             "| region | Mitsuba mean | bpm mean | difference | noise (1 sigma) |", "|---|---|---|---|---|"]
    h, w = ref.shape[:2]

    def row(name, sl):
        rm, bm = ref[sl].mean(), bpm[sl].mean()
        se_r = 0.5 * abs(halves[0][sl].mean() - halves[1][sl].mean())
        se_b = 0.5 * abs(imgs[0][sl].mean() - imgs[1][sl].mean())
        se = np.sqrt(se_r ** 2 + se_b ** 2) / rm
        lines.append(f"| {name} | {rm:.5f} | {bm:.5f} | {(bm / rm - 1) * 100:+.2f}% | {se * 100:.2f}% |")
        return bm / rm - 1

    row("whole image", (slice(None), slice(None)))
    for c, cname in enumerate("RGB"):
        rm, bm = ref[..., c].mean(), bpm[..., c].mean()
        lines.append(f"| channel {cname} | {rm:.5f} | {bm:.5f} | {(bm / rm - 1) * 100:+.2f}% | |")
    worst = 0.0
    for _, i, j, sl in regions(h, w):
        worst = max(worst, abs(row(f"column {i}, row {j}", sl)))
    rmse = float(np.sqrt(np.mean((bpm - ref) ** 2)))
    lines += ["", f"Worst region {worst * 100:.2f}%. RMSE between the two images {rmse:.4f}; "
              f"the reference's own RMSE {floor:.4f}."]
    write_report(outdir, "verify.md", lines)


def main():
    if len(sys.argv) == 3 and sys.argv[1] == "--_mitsuba-job":
        mitsuba_worker(sys.argv[2])
        return
    if len(sys.argv) == 3 and sys.argv[1] == "--rewrite-tables":
        ensure_venv(os.path.join(REPO, "build", "quality-venv"))
        rewrite_tables(sys.argv[2])
        return
    p = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0] + "\n\n" + "\n\n".join(__doc__.split("\n\n")[2:]),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scene", action="append", required=True,
                   help="a shipped scene's name (cornell_box, light_guide, room, caustic_glass, ...) "
                        "or the path of an OBJ with its .camera beside it; repeatable")
    p.add_argument("--width", type=int, default=0, help="image width (default: the camera file's)")
    p.add_argument("--height", type=int, default=0, help="image height (default: the camera file's)")
    p.add_argument("--budgets", default="20,60,180",
                   help="CPU-second budgets, comma-separated (default 20,60,180)")
    p.add_argument("--bpm-set", action="append", default=[], metavar="LABEL=FLAGS",
                   help="a bpm-render flag set to measure, e.g. 'photon r0.5=--radius-scale 0.5'; "
                        "repeatable; replaces the defaults ('photon=' and 'bpm path=--integrator path')")
    p.add_argument("--bpm-extra", action="append", default=[], metavar="LABEL=FLAGS",
                   help="a flag set measured in addition to the defaults; repeatable")
    p.add_argument("--mitsuba-sampler", default="multijitter",
                   help="Mitsuba's sampler for the equal-time path tracer (default multijitter: "
                        "stratified in every dimension, as bpm's pixel positions are over phases; "
                        "the reference always uses independent)")
    p.add_argument("--no-mitsuba-pt", action="store_true",
                   help="do not measure Mitsuba's path tracer at the budgets (the reference is still made)")
    p.add_argument("--bpm-time", action="store_true",
                   help="give bpm its budget as --time (wall seconds = budget / threads / the CPU share "
                        "of the last run) instead of --phases from a CPU-per-phase calibration; "
                        "on a loaded machine --time misses the CPU budget widely")
    p.add_argument("--ref-spp", type=int, default=65536,
                   help="reference samples per pixel, rendered as two halves (default 65536)")
    p.add_argument("--ref-max-depth", type=int, default=-1,
                   help="Mitsuba max_depth of the reference (-1: no limit, Russian roulette only; default)")
    p.add_argument("--threads", type=int, default=os.cpu_count(),
                   help="threads for bpm and Mitsuba (default: all cores, %(default)s here)")
    p.add_argument("--seed", type=int, default=1, help="first seed of the measured runs (default 1)")
    p.add_argument("--variant", default="auto",
                   help="Mitsuba variant: auto (llvm_ad_rgb when libLLVM 16+ is installed, else "
                        "scalar_rgb), llvm_ad_rgb or scalar_rgb")
    p.add_argument("--max-lanes", type=int, default=1 << 22,
                   help="most samples Mitsuba renders in one pass (memory; default 4M)")
    p.add_argument("--bpm-render", default=os.path.join(REPO, "build", "cpp_host", "bpm-render"),
                   help="the bpm-render binary (default build/cpp_host/bpm-render)")
    p.add_argument("--out", default=os.path.join(REPO, "build", "quality"),
                   help="output folder (default build/quality); references are cached in OUT/references")
    p.add_argument("--venv", default=os.path.join(REPO, "build", "quality-venv"),
                   help="virtual environment with mitsuba, numpy, matplotlib (made when missing; "
                        "default build/quality-venv)")
    p.add_argument("--verify", action="store_true",
                   help="instead of the benchmark: compare a long bpm path-traced render "
                        "(--integrator path --max-depth 1000) with the reference, in mean and per region")
    p.add_argument("--verify-spp", type=int, default=16384,
                   help="samples per pixel of the bpm render for --verify (default 16384)")
    args = p.parse_args()
    args.budgets = [float(b) for b in args.budgets.split(",") if b.strip()]
    args.out = os.path.abspath(args.out)
    ensure_venv(os.path.abspath(args.venv))
    if not os.path.exists(args.bpm_render):
        sys.exit(f"quality: {args.bpm_render} not found; build first (cmake --build build)")
    # Resolve the variant once, here, so that every child uses the same one.
    _, args.variant = setup_mitsuba(args.variant, args.threads)
    os.makedirs(args.out, exist_ok=True)
    runner = Runner(args)
    for name in args.scene:
        scene = Scene(name, args.width, args.height)
        if args.verify:
            verify(runner, scene, args)
        else:
            bench_scene(runner, scene, args)
            d = os.path.join(args.out, f"{scene.name}_{scene.width}x{scene.height}")
            print(open(os.path.join(d, "results.md")).read())


if __name__ == "__main__":
    main()
