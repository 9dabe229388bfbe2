#!/usr/bin/python3
"""Plots of `phasecast eval` output, like the paper's figures.

    tools/plot_eval.py errors EVAL.csv OUT.png   # Fig. 4: 0.5 s error over time, baselines beside it
    tools/plot_eval.py joints EVAL-joints.csv OUT.png  # Fig. 3: predicted vs observed joints

Uses Debian's python3-matplotlib (run with /usr/bin/python3).
"""
import argparse
import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def plot_joints(args) -> int:
    by_channel = {}
    with open(args.csv, newline="") as f:
        for r in csv.DictReader(f):
            by_channel.setdefault(r["channel"], []).append(r)
    if not by_channel:
        print(f"{args.csv}: no rows", file=sys.stderr)
        return 1
    fig, axes = plt.subplots(len(by_channel), 1, figsize=(10, 2.6 * len(by_channel)), sharex=True, squeeze=False)
    for ax, (channel, rows) in zip(axes[:, 0], by_channel.items()):
        segments = []
        for r in rows:
            if not segments or segments[-1][0] != r["segment"]:
                segments.append((r["segment"], []))
            segments[-1][1].append(r)
        for i, (name, seg) in enumerate(segments):
            t = [float(r["t_s"]) for r in seg]
            ax.plot(t, [float(r["observed_deg"]) for r in seg], color="k", lw=1.5, label="observed" if i == 0 else None)
            ax.plot(t, [float(r["predicted_deg"]) for r in seg], color="C0", lw=1.5, ls="--",
                    label="predicted 0.5 s ahead" if i == 0 else None)
            if i % 2:
                ax.axvspan(t[0], t[-1], color="0.92", zorder=0)
        ax.set_ylabel(f"{channel} (deg)")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right", ncol=2, frameon=False)
    axes[0, 0].set_title(args.title or "phasecast: predicted vs observed joint angles (on-line protocol)")
    axes[-1, 0].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mode", choices=["errors", "joints"])
    ap.add_argument("csv", help="CSV written by phasecast eval --csv")
    ap.add_argument("out", help="PNG to write")
    ap.add_argument("--title", default=None)
    args = ap.parse_args()
    if args.mode == "joints":
        return plot_joints(args)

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
    if "model_sd_rms_deg" in rows[0]:  # the spread phasecast states for its own error (older CSVs lack it)
        series["phasecast's stated sd"] = [float(r["model_sd_rms_deg"]) for r in rows]
    fig, ax = plt.subplots(figsize=(10, 4))
    styles = {"phasecast": dict(color="C0", lw=2), "zero velocity": dict(color="C3", lw=1, ls="--"),
              "average model": dict(color="C2", lw=1, ls=":"),
              "phasecast's stated sd": dict(color="C0", lw=1, alpha=0.6, ls="-.")}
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
    ax.set_title(args.title or "phasecast: 0.5 s forecast error (on-line protocol)")
    ax.legend(loc="upper center", ncol=len(series), bbox_to_anchor=(0.5, -0.15), frameon=False)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
