#!/usr/bin/env python3
"""The 3D forecast's figures over trials, by motion: mean over trials of each trial's
global and root-relative MPJPE, root and heading error at a step, for the model and the
baselines, and the model's +-2 std coverage; with each target's ratio.

Usage: tools/body_report.py DIR MANIFEST [--step 0.5]
  DIR       per-trial eval JSON files (tools/crossval.sh --keep DIR)
  MANIFEST  a data set's MANIFEST.tsv (columns file and label: walk, slow walk, run)
"""
import argparse, csv, glob, json, math, os, sys

PREDICTORS = ["model", "zero_velocity", "constant_velocity", "constant_root_velocity", "floor_root_velocity"]
METRICS = ["global_mpjpe_mm", "relative_mpjpe_mm", "root_error_mm", "heading_error_deg"]


def motion_of(label):
    return "run" if "run" in label else "walk" if "walk" in label else label


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dir")
    ap.add_argument("manifest")
    ap.add_argument("--step", default="0.5")
    a = ap.parse_args()
    labels = {}
    with open(a.manifest) as f:
        for row in csv.DictReader(f, delimiter="\t"):
            labels[os.path.splitext(row["file"])[0]] = motion_of(row.get("label", ""))
    groups = {}
    for path in sorted(glob.glob(os.path.join(a.dir, "*.json"))):
        name = os.path.splitext(os.path.basename(path))[0]
        body = json.load(open(path))["overall"].get("body")
        if body is None:
            continue
        groups.setdefault(labels.get(name, "other"), []).append(body)
    if not groups:
        sys.exit(f"body_report: no 3D scores in {a.dir}")
    for motion, trials in sorted(groups.items()):
        mean = lambda p, m: sum(t[p][m][a.step] for t in trials) / len(trials)
        points = len(trials[0].get("scored_joints", trials[0]["joints"]))
        print(f"{motion}s: {len(trials)} trials, {points} points of {len(trials[0]['joints'])} joints, at {a.step} s "
              "(mean over trials)")
        print("  %-24s %14s %14s %10s %10s" % ("predictor", "global_mm", "relative_mm", "root_mm", "heading_deg"))
        for p in PREDICTORS:
            print("  %-24s %14.1f %14.1f %10.1f %10.2f" % ((p,) + tuple(mean(p, m) for m in METRICS)))
        cover = sum(t["model"]["coverage_2std"] for t in trials) / len(trials)
        ratio = lambda m, p: mean("model", m) / mean(p, m)
        print("  model: global %.2fx the rigid pose at the root's 1 s mean velocity (%.2fx the same with the height "
              "held), root-relative %.2fx zero velocity's, root %.2fx the 1 s mean-velocity root's (%.2fx), heading "
              "%.2fx holding it; +-2 std covers %.1f %%"
              % (ratio("global_mpjpe_mm", "constant_root_velocity"), ratio("global_mpjpe_mm", "floor_root_velocity"),
                 ratio("relative_mpjpe_mm", "zero_velocity"), ratio("root_error_mm", "constant_root_velocity"),
                 ratio("root_error_mm", "floor_root_velocity"), ratio("heading_error_deg", "zero_velocity"),
                 100 * cover))


if __name__ == "__main__":
    main()
