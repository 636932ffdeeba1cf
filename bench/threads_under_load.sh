#!/usr/bin/env bash
# 1 and 2 threads on the standard scene (2000 steps), with both cores free and
# with one core held by a busy loop, for the polling team (default) and for
# rayon's fork-join (JAMRHEO_FORKJOIN=1), and two single-threaded processes
# side by side against one alone. Prints shear seconds per case.
#   bash bench/threads_under_load.sh
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --quiet --release -p dem-core --example shear_bench
bin=target/release/examples/shear_bench
run() { "$bin" --n 2000 --phi 0.60 --mu 0.5 --rate 1e-3 --steps 2000 --threads "$1" | sed -n 's/.*shear_s=\([0-9.]*\).*/\1/p'; }
for load in free busy; do
  hog=
  if [[ $load == busy ]]; then (while :; do :; done) & hog=$!; sleep 0.5; fi
  for mode in team forkjoin; do
    for t in 1 2; do
      if [[ $mode == forkjoin ]]; then s=$(JAMRHEO_FORKJOIN=1 run "$t"); else s=$(run "$t"); fi
      echo "cores=$load phases=$mode threads=$t shear_s=$s"
    done
  done
  [[ -n $hog ]] && kill "$hog"
done
# Two single-threaded runs side by side (what a sweep does with two workers),
# against one run alone: does the machine give each its full core?
alone=$(run 1)
"$bin" --n 2000 --phi 0.60 --mu 0.5 --rate 1e-3 --steps 2000 --threads 1 > /tmp/jamrheo_pair_$$.txt &
other=$!
beside=$(run 1)
wait "$other"
echo "one process alone shear_s=$alone; two side by side shear_s=$beside and $(sed -n 's/.*shear_s=\([0-9.]*\).*/\1/p' /tmp/jamrheo_pair_$$.txt)"
rm -f /tmp/jamrheo_pair_$$.txt
