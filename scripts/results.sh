#!/usr/bin/env bash
# Regenerates docs/results.md: runs every rehearsal, study and benchmark whose figures the
# README and docs/ quote, keeps their reports under out/results/, and writes the page from
# them with the commit and the machine they were measured on. Nothing in docs/results.md is
# typed by hand.
#
#   scripts/results.sh              everything (about 65 min on 2 cores)
#   scripts/results.sh --no-bench   all but the benchmarks (about 57 min)
#   scripts/results.sh --quick      the analytic rehearsals and studies only (about 28 min)
#
# Runs from anywhere; needs cargo and python3.
set -euo pipefail
cd "$(dirname "$0")/.."
quick=0
bench=1
for arg in "$@"; do
  case "$arg" in
    --quick) quick=1; bench=0 ;;
    --no-bench) bench=0 ;;
    *) echo "usage: scripts/results.sh [--quick|--no-bench]" >&2; exit 2 ;;
  esac
done
out=out/results
rm -rf "$out"
mkdir -p "$out"
cargo build --release --quiet
bin=target/release/teachless
# The commit measured, as it is now (results_md.py writes it into the page).
python3 scripts/results_md.py --commit >"$out/commit.txt"

log() { printf '[results] %s\n' "$*" >&2; }

# The rehearsal: the rendered twin on the default seed and four more, the analytic sensor on
# nine seeds. Each writes report.json (its wall time inside).
analytic_seeds="2012 1 2 3 4 5 6 7 8"
rendered_seeds="2012 1 2 3 4"
for s in $analytic_seeds; do
  log "rehearse --sensor analytic --seed $s"
  "$bin" rehearse --sensor analytic --seed "$s" --out "$out/rehearse_analytic_$s" >/dev/null 2>&1
done
if [ $quick = 0 ]; then
  for s in $rendered_seeds; do
    log "rehearse --seed $s (rendered)"
    "$bin" rehearse --seed "$s" --out "$out/rehearse_rendered_$s" >/dev/null 2>&1
  done
fi

# Studies over random placements: 200 analytic trials, the ablation on 40, and (full run)
# ten rendered trials.
log "study --trials 200 --seed 1"
"$bin" study --trials 200 --seed 1 --out "$out/study_200" >/dev/null 2>&1
log "study --trials 40 --seed 1 --ablation"
"$bin" study --trials 40 --seed 1 --ablation --out "$out/study_ablation_40" >/dev/null 2>&1
if [ $quick = 0 ]; then
  log "study --trials 10 --seed 1 --sensor rendered"
  "$bin" study --trials 10 --seed 1 --sensor rendered --out "$out/study_rendered_10" >/dev/null 2>&1
  # What each of the twin's harsh effects costs: the default scene (all on) and each effect
  # off alone, on the same trials' seeds.
  log "study --trials 3 --seed 1 --sensor rendered, each effect off"
  "$bin" study --trials 3 --seed 1 --sensor rendered \
    --vary lighting.flicker_depth=0..0 --vary sensor.bayer=0..0 --vary led.radiance_dn=0..0 \
    --vary optics.vignetting_corner=0..0 --vary optics.bloom_fraction=0..0 \
    --vary lighting.glare=0..0 --vary cue_cover.probability=0..0 \
    --vary-steps 1 --out "$out/study_effects" >/dev/null 2>&1
fi
# Cell designs side by side (`study compare`): the paper's tool, the near-tip LED, the
# default's two LEDs, three cameras with each tool, and six cues on the same 200 placements
# (analytic), and (full run) on ten rendered ones.
compare_scenes="scenes/paper_cell.toml scenes/tip_led_cell.toml scenes/glue_cell.toml scenes/three_camera_cell.toml scenes/three_camera_tip_led_cell.toml scenes/three_camera_axis_leds_cell.toml scenes/six_cue_cell.toml"
log "study compare --scenes $compare_scenes --trials 200 --seed 1"
# shellcheck disable=SC2086
"$bin" study compare --scenes $compare_scenes --trials 200 --seed 1 --out "$out/compare_200" >/dev/null 2>&1
# The local models near each target (`[teach] local_model`) on the paper's cell, the default
# and three cameras: scenes that extend the shipped ones by that key alone, written beside the results.
lm="$out/local_model_scenes"
mkdir -p "$lm"
lm_scenes=""
for cell in paper_cell glue_cell three_camera_cell; do
  for model in rigid_shift local_affine weighted_refit none; do
    printf 'extends = "../../../scenes/%s.toml"\n[teach]\nlocal_model = "%s"\n' "$cell" "$model" \
      >"$lm/${cell%_cell}_$model.toml"
    lm_scenes="$lm_scenes $lm/${cell%_cell}_$model.toml"
  done
done
log "study compare --scenes (local models) --trials 40 --seed 1"
# shellcheck disable=SC2086
"$bin" study compare --scenes $lm_scenes --trials 40 --seed 1 --out "$out/compare_local_models" >/dev/null 2>&1
# The camera models' skew (`[teach] camera_no_skew`): the default's free fit against the
# skew-free one on the same 200 placements (the scene written beside the results).
mkdir -p "$out/skew_scenes"
printf 'extends = "../../../scenes/glue_cell.toml"\n[teach]\ncamera_no_skew = true\n' \
  >"$out/skew_scenes/glue_cell_no_skew.toml"
log "study compare --scenes scenes/glue_cell.toml (skew-free) --trials 200 --seed 1"
"$bin" study compare --scenes scenes/glue_cell.toml "$out/skew_scenes/glue_cell_no_skew.toml" \
  --trials 200 --seed 1 --out "$out/compare_skew" >/dev/null 2>&1
# What remains, by source: the default scene with each of the twin's error sources taken out
# alone (one key group each, the scenes written beside the results), and all of them at once,
# on the same 200 placements: how much of the method's error and of the baseline's each source
# makes.
src="$out/source_scenes"
mkdir -p "$src"
sed 's/^enabled = true/enabled = false/' robots/abb_irb140/error_model.toml >"$src/error_model_off.toml"
ext='extends = "../../../scenes/glue_cell.toml"\n'
arm='[robot]\nerrors = "error_model_off.toml"\n'
# The two-LED tool's nominal offsets (robots/abb_irb140/irb140_axis_leds.urdf).
tool='[robot]\nled_true_m = [-0.019, 0.0, 0.128]\nmore_leds_true_m = [[-0.030, 0.0, 0.050]]\ntip_true_m = [0.0, 0.0, 0.150]\n'
cues='[analytic]\ncue_sigma_px = 0.0\ncovered_cue_sigma_px = 0.0\n'
print='[fixture]\ncue_print_sigma_m = 0.0\n'
glue='[cue_cover]\nprobability = 0.0\n'
led='[analytic]\nled_sigma_px = 0.0\n'
still='[vibration]\namplitude_px = 0.0\ndrift_px = 0.0\n'
printf "$ext$arm" >"$src/1_arm_exact.toml"
printf "$ext$tool" >"$src/2_tool_as_designed.toml"
printf "$ext$cues" >"$src/3_cues_without_noise.toml"
printf "$ext$print" >"$src/4_cues_printed_exactly.toml"
printf "$ext$glue" >"$src/5_no_glue_on_cues.toml"
printf "$ext$led" >"$src/6_led_without_noise.toml"
printf "$ext$still" >"$src/7_cameras_still.toml"
# Every source at once ([robot] and [analytic] each given once).
printf "$ext"'[robot]\nerrors = "error_model_off.toml"\nled_true_m = [-0.019, 0.0, 0.128]\nmore_leds_true_m = [[-0.030, 0.0, 0.050]]\ntip_true_m = [0.0, 0.0, 0.150]\n[analytic]\ncue_sigma_px = 0.0\ncovered_cue_sigma_px = 0.0\nled_sigma_px = 0.0\n'"$print$glue$still" \
  >"$src/8_every_source_out.toml"
source_scenes="scenes/glue_cell.toml $(ls "$src"/[0-9]_*.toml | tr '\n' ' ')"
log "study compare --scenes (each source out) --trials 200 --seed 1"
# shellcheck disable=SC2086
"$bin" study compare --scenes $source_scenes --trials 200 --seed 1 --out "$out/compare_sources" >/dev/null 2>&1
if [ $quick = 0 ]; then
  log "study compare --scenes $compare_scenes --trials 10 --seed 1 --sensor rendered"
  # shellcheck disable=SC2086
  "$bin" study compare --scenes $compare_scenes --trials 10 --seed 1 --sensor rendered \
    --out "$out/compare_rendered_10" >/dev/null 2>&1
fi
if [ $bench = 1 ]; then
  # The benchmarks (criterion's own estimates, read from target/criterion).
  log "cargo bench"
  rm -rf target/criterion
  cargo bench --quiet >"$out/bench.log" 2>&1
  cp -r target/criterion "$out/criterion"
fi

log "writing docs/results.md"
python3 scripts/results_md.py "$out" > docs/results.md.tmp
mv docs/results.md.tmp docs/results.md
log "done: docs/results.md"
