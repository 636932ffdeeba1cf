#!/usr/bin/env bash
# Cost per particle-step and memory per particle from N = 2000 to N = 128000
# (standard scene: phi 0.60, mu 0.5, rate 1e-3, Hooke, dt = t_c/50; preparation
# not timed), and 1 vs 2 threads. Every run does about the same total work.
#   bash bench/scaling.sh [N ...]
#   STEPS=2000 bash bench/scaling.sh   (the same steps, so the same strain and
#   state of the flow, for every N; the default gives every N the same total
#   work, so large N is measured over a shorter, earlier stretch of the run)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --quiet --release -p dem-core --example shear_bench
bin=target/release/examples/shear_bench
sizes=("${@:-2000 8000 32000 128000}")
printf "%8s %8s %8s %14s %10s %12s\n" N threads steps part_steps/s ns/p-step bytes/particle
for n in ${sizes[@]}; do
  if [[ -n "${STEPS:-}" ]]; then steps=$STEPS; else steps=$(( 40000000 / n )); (( steps < 300 )) && steps=300; fi
  for t in 1 2; do
    out=$($bin --n "$n" --steps "$steps" --threads "$t")
    rate=$(sed -n 's/^particle_steps_per_s=//p' <<<"$out")
    bpp=$(sed -n 's/.*bytes_per_particle=\([0-9]*\).*/\1/p' <<<"$out")
    printf "%8d %8d %8d %14.0f %10.1f %12s\n" "$n" "$t" "$steps" "$rate" "$(awk -v r="$rate" 'BEGIN{print 1e9/r}')" "$bpp"
  done
done
