#!/usr/bin/env python3
"""Plots bpm-bench's bench.csv with matplotlib: the share of each stage of a phase per scene and
store (stacked bars), and the phases per second over the kd-tree's (grouped bars, total and
median-phase speed-ups, with the 1.0 line). Writes PNG (and SVG or PDF, by extension) files.

    python3 cpp_host/apps/bpm-bench/plot.py build/bench/bench.csv            # -> build/bench/bench_*.png
    python3 cpp_host/apps/bpm-bench/plot.py bench.csv --out plots --format svg

Needs matplotlib (Debian: apt-get install python3-matplotlib). Exits with status 77, and a line
saying so, when matplotlib is missing (ctest counts that as skipped).
"""
import argparse
import csv
import os
import sys

STAGES = [("photon_search_share", "photon search"), ("photon_tracing_share", "photon tracing"),
          ("store_build_share", "store build"), ("geometry_share", "geometry"),
          ("luminance_share", "luminance"), ("other_share", "other")]
STAGE_COLOURS = ["#d64541", "#f2994a", "#9b59b6", "#3498db", "#2ecc71", "#a0a0a0"]
STORE_COLOURS = {"hash-tree": "#1f77b4", "kd-tree": "#7f7f7f", "hashed-grid": "#ff7f0e", "brute-force": "#2ca02c"}


def read_rows(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise SystemExit(f"{path}: no rows")
    missing = [c for c in ["scene", "store", "speedup_vs_kd", "median_speedup_vs_kd"] + [s for s, _ in STAGES]
               if c not in rows[0]]
    if missing:
        raise SystemExit(f"{path}: not a bpm-bench CSV (missing {', '.join(missing)})")
    return rows


def ordered(values):
    seen = []
    for v in values:
        if v not in seen:
            seen.append(v)
    return seen


def plot_shares(plt, rows, path):
    labels = [f"{r['scene']}\n{r['store']}" for r in rows]
    fig, ax = plt.subplots(figsize=(9, 0.45 * len(rows) + 1.8))
    left = [0.0] * len(rows)
    y = list(range(len(rows)))[::-1]
    for (key, name), colour in zip(STAGES, STAGE_COLOURS):
        share = [100.0 * float(r[key]) for r in rows]
        ax.barh(y, share, left=left, color=colour, label=name, height=0.75)
        for yi, l, s in zip(y, left, share):
            if s >= 6.0:
                ax.text(l + s / 2, yi, f"{s:.0f}%", ha="center", va="center", fontsize=7, color="white")
        left = [l + s for l, s in zip(left, share)]
    ax.set_yticks(y)
    ax.set_yticklabels(labels, fontsize=8)
    ax.set_xlim(0, 100)
    ax.set_xlabel("share of a phase's CPU time (%)")
    ax.set_title("bpm-bench: time per stage, by scene and photon store")
    ax.legend(ncol=3, fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.12 - 0.3 / len(rows)))
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_speedups(plt, rows, path):
    scenes = ordered(r["scene"] for r in rows)
    stores = ordered(r["store"] for r in rows)
    by = {(r["scene"], r["store"]): r for r in rows}
    fig, ax = plt.subplots(figsize=(max(6, 1.9 * len(scenes) + 2), 4.2))
    width = 0.8 / max(1, len(stores))
    top = max(1.2, max(max(float(r["speedup_vs_kd"]), float(r["median_speedup_vs_kd"])) for r in rows) * 1.18)
    pad = 0.035 * top
    for k, store in enumerate(stores):
        xs = [i + (k - (len(stores) - 1) / 2) * width for i in range(len(scenes))]
        total = [float(by[(s, store)]["speedup_vs_kd"]) if (s, store) in by else 0.0 for s in scenes]
        median = [float(by[(s, store)]["median_speedup_vs_kd"]) if (s, store) in by else 0.0 for s in scenes]
        bars = ax.bar(xs, total, width * 0.92, color=STORE_COLOURS.get(store, None), label=store)
        ax.scatter(xs, median, marker="D", s=18, color="black", zorder=3,
                   label="from the median phase" if k == 0 else None)
        for b, v, m in zip(bars, total, median):
            ax.text(b.get_x() + b.get_width() / 2, max(v, m) + pad, f"{v:.2f}x", ha="center", va="bottom",
                    fontsize=8)
    ax.axhline(1.0, color="black", linewidth=0.8)
    ax.set_xticks(range(len(scenes)))
    ax.set_xticklabels(scenes)
    ax.set_ylabel("phases per second over the kd-tree's (x)")
    ax.set_ylim(0, top)
    ax.set_title("bpm-bench: speed-up over the kd-tree, measured side by side")
    ax.legend(fontsize=8, loc="upper right")
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("csv", help="bench.csv written by bpm-bench")
    ap.add_argument("--out", help="folder for the plots (default: the CSV's)")
    ap.add_argument("--format", default="png", choices=["png", "svg", "pdf"])
    a = ap.parse_args()
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("plot.py: matplotlib is not installed (apt-get install python3-matplotlib)", file=sys.stderr)
        return 77
    rows = read_rows(a.csv)
    out = a.out or os.path.dirname(os.path.abspath(a.csv))
    os.makedirs(out, exist_ok=True)
    shares = os.path.join(out, f"bench_stages.{a.format}")
    speedups = os.path.join(out, f"bench_speedup.{a.format}")
    plot_shares(plt, rows, shares)
    plot_speedups(plt, rows, speedups)
    print(f"wrote {shares} and {speedups}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
