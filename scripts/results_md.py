#!/usr/bin/env python3
"""Writes docs/results.md (to stdout) from the reports scripts/results.sh left in OUT.

Every figure on the page is read from a report the project's own commands wrote
(report.json of `teachless rehearse`, summary.json of `teachless study`, criterion's
estimates.json of `cargo bench`); this script only formats them, with the commit and the
machine they were measured on.
"""

import csv
import json
import os
import platform
import statistics
import subprocess
import sys


def sh(*args):
    try:
        return subprocess.run(args, capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def machine():
    cpu = "unknown CPU"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    mem = "?"
    try:
        with open("/proc/meminfo") as f:
            kb = int(f.readline().split()[1])
            mem = f"{kb / 1024 / 1024:.0f} GiB"
    except (OSError, ValueError, IndexError):
        pass
    return f"{cpu}, {os.cpu_count()} cores, {mem}, {platform.system()} {platform.release()}"


def load(path):
    with open(path) as f:
        return json.load(f)


def mm(x):
    # Two decimals; a figure below 0.01 mm (the exact twin's) to four.
    if x is None:
        return "–"
    return f"{x:.4f}" if abs(x) < 0.01 else f"{x:.2f}"


def rehearsal_rows(out, sensor, seeds):
    rows = []
    for s in seeds:
        p = os.path.join(out, f"rehearse_{sensor}_{s}", "report.json")
        if os.path.exists(p):
            rows.append((s, load(p)))
    return rows


def rehearsal_table(rows):
    lines = [
        "| seed | p50 | p95 | max | max orientation | baseline p95 | baseline / method | "
        "re-teach p95 | repeat p95 | bend, arcs RMS / max | bend, lines RMS / max | wall |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s, r in rows:
        m = r["summary"]
        rt = r.get("reteach") or {}
        arcs = r.get("arcs") or {}
        a, li = arcs.get("arcs", {}), arcs.get("lines", {})
        lines.append(
            f"| {s} | {mm(m['p50_error_mm'])} mm | {mm(m['p95_error_mm'])} mm | "
            f"{mm(m['max_error_mm'])} mm | {m['max_error_deg']:.3f}° | "
            f"{mm(m['baseline_p95_error_mm'])} mm | {m['gain_p95']:.2f}× | "
            f"{mm(rt.get('p95_error_mm'))} mm | {mm(m['repeat_p95_error_mm'])} mm | "
            f"{mm(a.get('rms_mm'))} / {mm(a.get('max_mm'))} mm | "
            f"{mm(li.get('rms_mm'))} / {mm(li.get('max_mm'))} mm | {m['total_wall_s']:.1f} s |"
        )
    return "\n".join(lines)


def study_line(name, cmd, s):
    ablation = s.get("no_refit_p95_error_mm")
    failed = s.get("trials_failed", 0)
    trials = f"{s['trials']}" + (f" ({failed} stopped)" if failed else "")
    return (
        f"| {name} | `{cmd}` | {trials} | {mm(s['p50_error_mm'])} mm | "
        f"{mm(s['p95_error_mm'])} mm | {mm(s['max_error_mm'])} mm | "
        f"{mm(s['baseline_p95_error_mm'])} mm | "
        f"{s['baseline_p95_error_mm'] / s['p95_error_mm']:.2f}× | {mm(s['max_spread_mm'])} mm | "
        f"{mm(ablation)}{' mm' if ablation is not None else ''} | {s['wall_s']:.1f} s |"
    )


def bench_rows(out):
    root = os.path.join(out, "criterion")
    rows = []
    if not os.path.isdir(root):
        return rows
    for dirpath, _dirs, files in os.walk(root):
        if "estimates.json" in files and os.path.basename(dirpath) == "new":
            est = load(os.path.join(dirpath, "estimates.json"))
            bench = os.path.join(dirpath, "benchmark.json")
            name = os.path.relpath(os.path.dirname(dirpath), root)
            if os.path.exists(bench):
                name = load(bench).get("full_id", name)
            rows.append((name, est["median"]["point_estimate"]))
    return sorted(rows)


def duration(ns):
    for unit, k in (("s", 1e9), ("ms", 1e6), ("µs", 1e3)):
        if ns >= k:
            return f"{ns / k:.3g} {unit}"
    return f"{ns:.3g} ns"


def current_commit():
    """The checked-out commit, marked when the tree differs from it (the page itself, the last
    run's about to be replaced, does not count)."""
    commit = sh("git", "rev-parse", "--short=12", "HEAD")
    dirty = sh("git", "status", "--porcelain", "--untracked-files=no", "--", ".",
               ":(exclude)docs/results.md")
    if dirty and dirty != "unknown":
        commit += " (with uncommitted changes)"
    return commit


def main():
    if sys.argv[1:] == ["--commit"]:
        # For results.sh, at the start of a run: the commit it is about to measure.
        print(current_commit())
        return
    out = sys.argv[1]
    # The commit the figures were measured at: results.sh records it when the run starts (an
    # edit made while it runs changes nothing it measured); run alone, this script takes the
    # tree as it is now.
    stamp = os.path.join(out, "commit.txt")
    if os.path.exists(stamp):
        with open(stamp) as f:
            commit = f.read().strip()
    else:
        commit = current_commit()
    print("# Results")
    print()
    print(
        "Written by `scripts/results.sh` from the reports of the commands below; not edited by "
        "hand. Terms (p50/p95 pooling, spread, baseline, re-teach, ablation, analytic sensor) "
        "are defined in [conventions.md](conventions.md#results-vocabulary); what limits these "
        "figures is in [findings.md](findings.md)."
    )
    print()
    print(f"- commit: `{commit}`")
    print(f"- measured: {sh('date', '-u', '+%Y-%m-%d %H:%M UTC')}")
    print(f"- machine: {machine()}")
    print(f"- toolchain: {sh('rustc', '--version')}")
    print()

    for sensor, title, seeds in (
        ("rendered", "rendered twin (the quick start's `cargo run --release -- rehearse`)",
         ["2012", "1", "2", "3", "4"]),
        ("analytic", "analytic sensor (`rehearse --sensor analytic`)",
         ["2012"] + [str(k) for k in range(1, 9)]),
    ):
        rows = rehearsal_rows(out, sensor, seeds)
        if not rows:
            continue
        print(f"## Rehearsal, {title}")
        print()
        print(
            "Default scene (`scenes/glue_cell.toml`), 15 targets from the CAD glue path; "
            "tool-tip error against the twin's ground truth. Command: "
            f"`teachless rehearse{' --sensor analytic' if sensor == 'analytic' else ''} "
            "--seed N`."
        )
        print()
        print(rehearsal_table(rows))
        print()
        p95 = [r["summary"]["p95_error_mm"] for _, r in rows]
        base = [r["summary"]["baseline_p95_error_mm"] for _, r in rows]
        print(
            f"Over these {len(rows)} seeds: p95 median {statistics.median(p95):.2f} mm "
            f"(range {min(p95):.2f}–{max(p95):.2f} mm), baseline p95 median "
            f"{statistics.median(base):.2f} mm (range {min(base):.2f}–{max(base):.2f} mm)."
        )
        print()

    studies = [
        ("analytic", "teachless study --trials 200 --seed 1", "study_200"),
        ("ablation", "teachless study --trials 40 --seed 1 --ablation", "study_ablation_40"),
        ("rendered", "teachless study --trials 10 --seed 1 --sensor rendered", "study_rendered_10"),
    ]
    found = [(n, c, load(os.path.join(out, d, "summary.json")))
             for n, c, d in studies if os.path.exists(os.path.join(out, d, "summary.json"))]
    if found:
        print("## Studies over random placements")
        print()
        print(
            "The fixture placed anywhere within the scene's placement range (±20 mm, ±5°); "
            "errors pooled over every target of every trial."
        )
        print()
        print("| study | command | trials | p50 | p95 | max | baseline p95 | baseline / method | "
              "largest spread of one target | p95 without refinement (ablation) | wall |")
        print("|---|---|---|---|---|---|---|---|---|---|---|")
        for n, c, s in found:
            print(study_line(n, c, s))
        print()
        stopped = [(n, f) for n, _, s in found for f in s.get("failures", [])]
        if stopped:
            print("Trials that stopped before they taught (the error figures are over the others):")
            print()
            for n, f in stopped:
                print(f"- {n}: {f}")
            print()

    comparisons = [
        (d, cmd) for d, cmd in (
            ("compare_200", "--trials 200 --seed 1"),
            ("compare_rendered_10", "--trials 10 --seed 1 --sensor rendered"),
            ("compare_local_models", "--trials 40 --seed 1"),
            ("compare_skew", "--trials 200 --seed 1"),
            ("compare_sources", "--trials 200 --seed 1"),
        ) if os.path.exists(os.path.join(out, d, "compare.json"))
    ]
    if comparisons:
        print("## Cell designs compared")
        print()
        print(
            "`teachless study compare`: the same study (the same trial seeds: the same "
            "placements and noise draws) on each scene; errors pooled over every target of "
            "every trial that taught. What each tool is: the scenes' own comments, and "
            "[findings.md](findings.md)."
        )
        print()
        for d, cmd in comparisons:
            c = load(os.path.join(out, d, "compare.json"))
            scenes = " ".join(os.path.relpath(str(r["path"])) for r in c["rows"])
            if d == "compare_local_models":
                print("The local model near each target (`[teach] local_model`: the rigid shift, "
                      "the local affine correction, the paper's weighted refit, none), each "
                      "scene the shipped one with that "
                      "key alone (written by the script into `out/results/local_model_scenes/`):")
                print()
            if d == "compare_skew":
                print("The camera models' skew: the paper's free 18-parameter fit (the "
                      "default) against the fit with the image axes held orthogonal "
                      "(`[teach] camera_no_skew = true`, the scene written by the script into "
                      "`out/results/skew_scenes/`; why it costs: [findings.md](findings.md), "
                      "\"Skew-free camera models\"):")
                print()
            if d == "compare_sources":
                print("What remains, by source: the default scene with each of the twin's error "
                      "sources taken out alone, and all of them at once (the scenes written by "
                      "the script into `out/results/source_scenes/`: 1 the arm as its URDF says, "
                      "no joint offsets, link errors, compliance or repeatability; 2 the tool's "
                      "LEDs and tip where its URDF puts them; 3 the cues found without noise, "
                      "covered or not; 4 the cues printed where the fixture's drawing puts them; "
                      "5 no glue on a cue; 6 the LEDs found without noise; 7 the cameras without "
                      "vibration or drift; 8 all of these). What a row gains on the first is "
                      "what that source costs; what the last leaves is the method's own error:")
                print()
            print(f"`teachless study compare --scenes {scenes} {cmd}`")
            print()
            print("| scene | trials | p50 | p95 | max | baseline p95 | baseline / method | "
                  "largest spread of one target |")
            print("|---|---|---|---|---|---|---|---|")
            for r in c["rows"]:
                trials = str(r["trials"])
                if r.get("trials_failed"):
                    trials += f" ({r['trials_failed']} stopped)"
                p95, base = r["p95_error_mm"], r["baseline_p95_error_mm"]
                # No ratio of two errors both under 0.01 mm (the exact twin's rounding).
                gain = (f"{base / p95:.2f}×" if p95 and base is not None and p95 >= 0.01
                        else "–")
                print(f"| `{r['path']}` | {trials} | {mm(r['p50_error_mm'])} mm | "
                      f"{mm(r['p95_error_mm'])} mm | {mm(r['max_error_mm'])} mm | "
                      f"{mm(r['baseline_p95_error_mm'])} mm | {gain} | "
                      f"{mm(r['max_spread_mm'])} mm |")
            print()
            stopped = [r for r in c["rows"] if r.get("failures")]
            if stopped:
                print("Trials that stopped before they taught (at most five a scene; every one "
                      "is in the comparison's `compare.json`):")
                print()
                for r in stopped:
                    for f in r["failures"][:5]:
                        print(f"- {r['scene']}: {f}")
                    if len(r["failures"]) > 5:
                        print(f"- {r['scene']}: … and {len(r['failures']) - 5} more")
                print()

    effects = os.path.join(out, "study_effects")
    if os.path.exists(os.path.join(effects, "summary.json")):
        print("## What each effect of the harsh twin costs")
        print()
        print(
            "`teachless study --trials 3 --seed 1 --sensor rendered --vary "
            "lighting.flicker_depth=0..0 --vary sensor.bayer=0..0 --vary led.radiance_dn=0..0 "
            "--vary optics.vignetting_corner=0..0 --vary optics.bloom_fraction=0..0 "
            "--vary lighting.glare=0..0 --vary cue_cover.probability=0..0 "
            "--vary-steps 1`: the default scene with every effect on, and each effect off alone "
            "on the same three trials' seeds (random placements; errors pooled over the 45 "
            "targets). Three trials scatter: a difference under about 0.3 mm is within their "
            "noise."
        )
        print()
        print("| scene | trials | p50 | p95 | baseline p95 | LED candidates refused | "
              "LED bursts missed |")
        print("|---|---|---|---|---|---|---|")
        s = load(os.path.join(effects, "summary.json"))
        v = s.get("vision", {})
        print(f"| every effect on (flicker 25 %, Bayer, mirror images, vignetting, bloom, glare, glue on a cue in 30 % of placements) | {s['trials']} | "
              f"{mm(s['p50_error_mm'])} mm | {mm(s['p95_error_mm'])} mm | "
              f"{mm(s['baseline_p95_error_mm'])} mm | {v.get('led_candidates_rejected', '–')} | "
              f"{v.get('led_missed', '–')} of {v.get('led_bursts', '–')} |")
        names = {
            "lighting.flicker_depth": "steady light (`lighting.flicker_depth = 0`)",
            "sensor.bayer": "full-colour sensor (`sensor.bayer = false`)",
            "led.radiance_dn": "no mirror images, no bloom (`led.radiance_dn = 0`)",
            "optics.vignetting_corner": "no vignetting (`optics.vignetting_corner = 0`)",
            "optics.bloom_fraction": "no bloom (`optics.bloom_fraction = 0`)",
            "lighting.glare": "no lamp highlights (`lighting.glare = 0`)",
            "cue_cover.probability": "no glue on the cues (`cue_cover.probability = 0`)",
        }
        vision = {}
        with open(os.path.join(effects, "trials.jsonl")) as f:
            for line in f:
                r = json.loads(line)
                if r.get("vary"):
                    k = r["vary"]["key"]
                    acc = vision.setdefault(k, [0, 0, 0])
                    rv = r.get("vision", {})
                    acc[0] += rv.get("led_candidates_rejected", 0)
                    acc[1] += rv.get("led_missed", 0)
                    acc[2] += rv.get("led_bursts", 0)
        with open(os.path.join(effects, "sweeps.csv")) as f:
            rows = list(csv.DictReader(f))
        for row in rows:
            k = row["key"]
            rej, missed, bursts = vision.get(k, ["–", "–", "–"])
            print(f"| {names.get(k, k)} | {row['trials']} | {float(row['p50_error_mm']):.2f} mm | "
                  f"{float(row['p95_error_mm']):.2f} mm | "
                  f"{float(row['baseline_p95_error_mm']):.2f} mm | {rej} | {missed} of {bursts} |")
        print()

    benches = bench_rows(out)
    if benches:
        print("## Benchmarks")
        print()
        print("`cargo bench`: criterion's median per benchmark.")
        print()
        print("| benchmark | median |")
        print("|---|---|")
        for name, ns in benches:
            print(f"| `{name}` | {duration(ns)} |")
        print()


if __name__ == "__main__":
    main()
