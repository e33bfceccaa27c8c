#!/usr/bin/env bash
# Counts the instructions the CPU-heavy parts of the engine and the twin execute per call
# (valgrind's callgrind): a figure that, unlike a wall time, does not move with this shared
# machine's load (its wall times drift by 20-45 % between runs of the same binary). For speed
# work: run before and after a change, on the same toolchain. The benchmarks' times in
# docs/results.md stay the record of speed; these counts only say whether a change did less.
#
#   scripts/instructions.sh        every workload (about a minute on 2 cores, once built)
#
# Prints one line per workload: its name, instructions per call, and the calls counted.
# Needs valgrind (Debian: valgrind) and python3; builds the release binary and benchmarks.
set -euo pipefail
cd "$(dirname "$0")/.."
command -v valgrind >/dev/null || { echo "scripts/instructions.sh needs valgrind" >&2; exit 2; }
cargo build --release --quiet
cargo bench --no-run --quiet
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

bench_bin() {
  # The newest built benchmark executable of that name.
  ls -t target/release/deps/"$1"-* | grep -v '\.d$' | head -1
}

# per_call OUT SYMBOL NAME: the inclusive instructions of SYMBOL per call, from callgrind's
# output file OUT (the callers' call counts summed).
per_call() {
  callgrind_annotate --inclusive=yes --tree=caller "$1" 2>/dev/null | python3 -c '
import re, sys
symbol, name = sys.argv[1], sys.argv[2]
best = None
calls = 0
for line in sys.stdin:
    m = re.match(r"\s*([\d,]+) \([^)]*\)\s+(<|\*)\s+(.*)$", line.rstrip())
    if not m:
        calls = 0
        continue
    ir, kind, rest = m.groups()
    if kind == "<":
        n = re.search(r"\(([\d,]+)x\)(?: \[[^]]*\])?$", rest)
        calls += int(n.group(1).replace(",", "")) if n else 0
        continue
    where = re.sub(r" \[[^]]*\]$", "", rest)
    if where.split(":", 1)[-1] == symbol and calls > 0:
        ir = int(ir.replace(",", ""))
        if best is None or ir > best[0]:
            best = (ir, calls)
    calls = 0
if best is None:
    sys.exit(f"{name}: {symbol} was not called")
ir, n = best
print(f"{name:<44} {ir / n:>16,.0f} instructions per call ({n} calls)")
' "$2" "$3"
}

run() {
  valgrind --tool=callgrind --callgrind-out-file="$work/cg.out" "$@" >/dev/null 2>&1
}

# One analytic study trial (seed 7's first placement): the arm's simulation is most of it.
run target/release/teachless study --trials 1 --jobs 1 --seed 7 --sensor analytic --out "$work/study"
per_call "$work/cg.out" "teachless::study::rehearsal::rehearse_into" "analytic study trial"
per_call "$work/cg.out" "rapier3d::pipeline::physics_pipeline::PhysicsPipeline::step" "one rapier step (the arm; a few the fixture's)"

# The vision benchmarks' workloads (criterion runs them as often as its time allows).
vision=$(bench_bin vision)
run "$vision" --bench demosaic_bilinear_640x480 --profile-time 1
per_call "$work/cg.out" "teachless::vision::bayer::demosaic_bilinear" "demosaic, one 640x480 frame"
run "$vision" --bench fiducials_640x480 --profile-time 1
per_call "$work/cg.out" "teachless::vision::fiducial::detect_fiducials" "fiducial detection, one frame"

# Left out: work that rayon spreads over threads (the burst composition, the LED detector's
# accumulation). Callgrind charges a worker thread's instructions to that thread's own call
# stack, so a per-call count of the function that started them would miss them.
