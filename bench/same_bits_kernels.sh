#!/usr/bin/env bash
# bench/same_bits.sh of BIN_A against BIN_B with each contact-kernel build of
# BIN_B forced (--kernel portable, avx2, avx512): every build must leave
# every bit of the six trajectories of BIN_A alone. A build the CPU lacks
# is reported and skipped.
#   bash bench/same_bits_kernels.sh BIN_A BIN_B
set -uo pipefail
a=$1; b=$(readlink -f "$2"); bad=0
dir=$(mktemp -d); trap 'rm -rf "$dir"' EXIT
for k in portable avx2 avx512; do
  if ! "$b" --n 100 --steps 1 --kernel "$k" >/dev/null 2>&1; then
    echo "kernel=$k: not on this CPU, skipped"; continue
  fi
  printf '#!/bin/sh\nexec "%s" --kernel %s "$@"\n' "$b" "$k" > "$dir/$k"; chmod +x "$dir/$k"
  echo "kernel=$k"
  bash "$(dirname "$0")/same_bits.sh" "$a" "$dir/$k" || bad=1
done
exit $bad
