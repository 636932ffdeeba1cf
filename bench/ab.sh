#!/usr/bin/env bash
# Interleaved A/B of two shear_bench binaries (or one binary with two sets of
# extra options) on the standard scene: best and mean shear time of R runs each.
# The machine is shared and noisy, so only side-by-side ratios mean anything.
#   bash bench/ab.sh BIN_A BIN_B [R] [-- extra shear_bench options for both]
#   A="--threads 1" B="--threads 2" bash bench/ab.sh BIN BIN 5   (per-side options)
# Building an older commit for comparison:
#   git worktree add /tmp/old <commit> && (cd /tmp/old && cargo build --release -p dem-core --example shear_bench)
set -euo pipefail
a=$1; b=$2; r=${3:-5}; shift $(( $# >= 3 ? 3 : $# )); [[ "${1:-}" == "--" ]] && shift
common=(--n 2000 --phi 0.60 --mu 0.5 --rate 1e-3 --steps 6000 --threads 1 "$@")
for k in $(seq "$r"); do
  for side in A B; do
    bin=$a; extra=${A:-}; [[ $side == B ]] && { bin=$b; extra=${B:-}; }
    # shellcheck disable=SC2086
    s=$("$bin" "${common[@]}" $extra | sed -n 's/.*shear_s=\([0-9.]*\).*/\1/p')
    echo "$side $s"
  done
done | awk '{ if (!($1 in m) || $2 < m[$1]) m[$1] = $2; t[$1] += $2; c[$1]++ }
  END { for (k in m) printf "%s best %.3f s mean %.3f s (%d runs)\n", k, m[k], t[k] / c[k], c[k];
        printf "best A/B = %.3f\n", m["A"] / m["B"] }'
