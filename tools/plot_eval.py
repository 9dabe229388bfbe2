#!/usr/bin/python3
"""Plot `phasecast eval --csv` output like the paper's Fig. 4: the 0.5 s forecast
error over time, segment boundaries marked, baselines beside it.

    tools/plot_eval.py EVAL.csv OUT.png [--title TEXT]

Uses Debian's python3-matplotlib (run with /usr/bin/python3).
"""
import argparse
import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("csv", help="CSV written by phasecast eval --csv")
    ap.add_argument("out", help="PNG to write")
    ap.add_argument("--title", default="phasecast: 0.5 s forecast error (on-line protocol)")
    args = ap.parse_args()

    rows = []
    with open(args.csv, newline="") as f:
        for r in csv.DictReader(f):
            rows.append(r)
    if not rows:
        print(f"{args.csv}: no rows", file=sys.stderr)
        return 1
    t = [float(r["t_s"]) for r in rows]
    series = {
        "phasecast": [float(r["model_rmse_deg"]) for r in rows],
        "zero velocity": [float(r["zero_velocity_rmse_deg"]) for r in rows],
        "average model": [float(r["average_model_rmse_deg"]) for r in rows],
    }
    fig, ax = plt.subplots(figsize=(10, 4))
    styles = {"phasecast": dict(color="C0", lw=2), "zero velocity": dict(color="C3", lw=1, ls="--"),
              "average model": dict(color="C2", lw=1, ls=":")}
    top = max(max(v) for v in series.values())
    # One line per segment (frames between segments are not scored), shaded alternately.
    bounds, start = [], 0
    for i in range(1, len(rows) + 1):
        if i == len(rows) or rows[i]["segment"] != rows[start]["segment"]:
            bounds.append((start, i))
            start = i
    for index, (a, b) in enumerate(bounds):
        for name, values in series.items():
            ax.plot(t[a:b], values[a:b], label=name if index == 0 else None, **styles[name])
        if index % 2:
            ax.axvspan(t[a], t[b - 1], color="0.92", zorder=0)
        ax.text(0.5 * (t[a] + t[b - 1]), top * 1.02, rows[a]["segment"], ha="center", va="bottom")
    ax.set_ylim(0, top * 1.25)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("RMSE over channels (deg)")
    ax.set_title(args.title)
    ax.legend(loc="upper center", ncol=3, bbox_to_anchor=(0.5, -0.15), frameon=False)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
