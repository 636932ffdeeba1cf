#!/usr/bin/env bash
# Do two shear_bench binaries (say, before and after a speed change) produce
# bit-identical trajectories? Runs a set of scenes that take every kernel path
# (Hooke/Hertz, friction on/off, mono/poly, gamma_t, dilute) at 1 and 2
# threads and compares the `state_hash` lines.
#   bash bench/same_bits.sh BIN_A BIN_B
set -uo pipefail
a=$1; b=$2; bad=0
scenes=(
  "--phi 0.60 --mu 0.5"
  "--phi 0.60 --mu 0"
  "--phi 0.62 --mu 0.1 --contact hertz"
  "--phi 0.58 --mu 0.5 --poly 0.2"
  "--phi 0.55 --mu 1.0 --gamma-t 0.2 --poly 0.1 --contact hertz"
  "--phi 0.30 --mu 0.5 --rate 0.1"
)
for s in "${scenes[@]}"; do
  for t in 1 2; do
    # shellcheck disable=SC2086
    ha=$("$a" --n 2000 --steps 1500 --sample 50 --threads $t $s | sed -n 's/^state_hash=//p')
    # shellcheck disable=SC2086
    hb=$("$b" --n 2000 --steps 1500 --sample 50 --threads $t $s | sed -n 's/^state_hash=//p')
    if [[ -n "$ha" && "$ha" == "$hb" ]]; then r=same; else r=DIFFERENT; bad=1; fi
    echo "$r threads=$t $s ($ha $hb)"
  done
done
exit $bad
