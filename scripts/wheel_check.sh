#!/usr/bin/env bash
# Build the jamrheo wheel and prove it installs and runs where there is no Rust.
#
#   scripts/wheel_check.sh [--keep DIR] [--ref REV] [--no-zig]
#
#   --keep DIR  copy the checked wheel into DIR (the wheel to give cluster nodes)
#   --ref REV   build the committed tree at REV (git archive) instead of the
#               work tree with whatever uncommitted edits it holds
#   --no-zig    link with the host toolchain instead of zig: the wheel is then
#               tagged for the host's glibc (manylinux_2_34 on glibc 2.34+)
#               rather than manylinux2014 (glibc 2.17)
#
# Environment: WHEEL_CHECK_PYTHONS, the interpreters to install the wheel into,
# one fresh venv each (default: python3), e.g. "python3.10 python3.13".
#
# Steps: (1) maturin build --release in a private CARGO_TARGET_DIR, linked by
# zig against glibc 2.17, and the tag checked (abi3, manylinux, and no glibc
# symbol newer than the tag allows); (2) for each interpreter a fresh venv,
# the wheel installed with PATH holding no cargo/rustc/rustup and pip allowed
# binaries only; (3) from outside the repository: import jamrheo (from the
# venv, not the source tree), a Rust panic surfacing as EnginePanicError, and
# a short real `jamrheo run --json` with finite positive p and tau; (4) the
# wheel's name and size. Any failure exits nonzero. Temp dirs are removed.
set -euo pipefail

keep=""
ref=""
zig=1
while [[ $# -gt 0 ]]; do
    case "$1" in
        --keep) [[ $# -ge 2 ]] || { echo "--keep needs a directory" >&2; exit 2; }
                keep="$2"; shift 2 ;;
        --ref) [[ $# -ge 2 ]] || { echo "--ref needs a revision" >&2; exit 2; }
               ref="$2"; shift 2 ;;
        --no-zig) zig=0; shift ;;
        -h|--help) sed -n '2,23p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) echo "unknown argument: $1 (see --help)" >&2; exit 2 ;;
    esac
done
if [[ -n "$keep" ]]; then
    mkdir -p "$keep"
    keep="$(cd "$keep" && pwd)"
fi

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
tmp="$(mktemp -d "${TMPDIR:-/tmp}/wheel_check.XXXXXX")"
trap 'rm -rf "$tmp"' EXIT
trap 'exit 130' INT
trap 'exit 143' TERM
start=$SECONDS

fail() { echo "wheel_check: FAIL: $*" >&2; exit 1; }
step() { printf '\n== %s (%ds)\n' "$*" "$((SECONDS - start))"; }

# ---------------------------------------------------------------- 1. build
step "build"
src="$repo"
if [[ -n "$ref" ]]; then
    src="$tmp/src"
    mkdir "$src"
    git -C "$repo" archive --format=tar "$ref" | tar -x -C "$src"
    echo "building $ref = $(git -C "$repo" rev-parse --short "$ref^{commit}")"
else
    echo "building the work tree $repo ($(git -C "$repo" rev-parse --short HEAD 2>/dev/null || echo '?')$(
        [[ -n "$(git -C "$repo" status --porcelain --untracked-files=no 2>/dev/null)" ]] && echo ' + uncommitted edits'))"
fi
command -v cargo >/dev/null || fail "building needs a Rust toolchain (cargo on PATH); installing does not"
build_py="$(command -v python3)" || fail "python3 not found"
"$build_py" -m venv "$tmp/build-venv"
# maturin in the range pyproject.toml asks for; ziglang is the zig linker
# (from PyPI) that lets the wheel target glibc 2.17 from a newer host.
build_pkgs=("maturin>=1.9.4,<2")
[[ $zig -eq 1 ]] && build_pkgs+=("ziglang==0.17.1")
"$tmp/build-venv/bin/python" -m pip install -q --only-binary=:all: "${build_pkgs[@]}"
maturin_args=(build --release --out "$tmp/wheels")
[[ $zig -eq 1 ]] && maturin_args+=(--zig --compatibility manylinux2014)
(
    cd "$src"
    # The build venv goes first on PATH so maturin finds `python3 -m ziglang`.
    PATH="$tmp/build-venv/bin:$PATH" CARGO_TARGET_DIR="$tmp/target" \
        maturin "${maturin_args[@]}"
)
shopt -s nullglob
wheels=("$tmp"/wheels/*.whl)
shopt -u nullglob
[[ ${#wheels[@]} -eq 1 ]] || fail "expected one wheel, found ${#wheels[@]}"
wheel="${wheels[0]}"
name="$(basename "$wheel")"
[[ "$name" == *abi3* ]] || fail "$name is not an abi3 wheel"
[[ "$name" == *manylinux* ]] || fail "$name is not a manylinux wheel (plain linux_* wheels only run where they were built)"

# The tag's glibc (manylinux_X_Y) must cover every versioned glibc symbol.
tag_glibc="$(sed -nE 's/.*manylinux_([0-9]+)_([0-9]+)_.*/\1.\2/p' <<<"$name")"
[[ -n "$tag_glibc" ]] || fail "no manylinux_X_Y tag in $name"
if command -v objdump >/dev/null; then
    mkdir "$tmp/unpacked"
    "$build_py" -c 'import sys, zipfile; zipfile.ZipFile(sys.argv[1]).extractall(sys.argv[2])' \
        "$wheel" "$tmp/unpacked"
    need="$(find "$tmp/unpacked" -name '*.so' -exec objdump -T {} + \
        | { grep -oE 'GLIBC_[0-9]+(\.[0-9]+)+' || true; } | sed 's/GLIBC_//' | sort -uV | tail -n 1)"
    [[ -n "$need" ]] || fail "no versioned glibc symbols found in the extension"
    [[ "$(printf '%s\n%s\n' "$need" "$tag_glibc" | sort -V | tail -n 1)" == "$tag_glibc" ]] \
        || fail "the extension needs GLIBC_$need but the tag promises glibc $tag_glibc"
    echo "extension needs glibc >= $need; tag says $tag_glibc: ok"
else
    echo "objdump not found: glibc symbol versions not checked (maturin's own audit still ran)"
fi

# ------------------------------------------------- 2./3. install and run, no Rust
# A PATH of the standard system directories that hold no Rust tool.
clean_path=""
for d in /usr/local/bin /usr/bin /bin; do
    [[ -d "$d" && ! -e "$d/cargo" && ! -e "$d/rustc" && ! -e "$d/rustup" ]] \
        && clean_path="${clean_path:+$clean_path:}$d"
done
mkdir "$tmp/run"   # the working directory: outside the repository
read -r -a pythons <<<"${WHEEL_CHECK_PYTHONS:-python3}"
i=0
for py in "${pythons[@]}"; do
    i=$((i + 1))
    venv="$tmp/venv$i"
    # Resolve the interpreter with the caller's PATH (pyenv shims and the like).
    real_py="$("$py" -c 'import sys; print(sys.executable)')" || fail "$py does not run"
    step "install into a fresh venv without Rust: $("$real_py" -VV | head -n 1)"
    "$real_py" -m venv "$venv"
    (
        cd "$tmp/run"
        export PATH="$venv/bin:$clean_path"
        unset CARGO_HOME RUSTUP_HOME RUSTUP_TOOLCHAIN CARGO RUSTC RUSTFLAGS CARGO_TARGET_DIR \
              PYTHONPATH PYTHONHOME VIRTUAL_ENV
        if found="$(command -v cargo rustc rustup)"; then
            fail "a Rust tool is on the install PATH: $found"
        fi
        echo "PATH=$PATH (no cargo, rustc or rustup on it)"
        # Binaries only: nothing may be compiled on a node.
        python -m pip install -q --only-binary=:all: "$wheel"

        # The deliberate panic prints its message on stderr: kept out of sight
        # unless the check fails.
        python - "$venv" 2>"$tmp/run/panic$i.err" <<'EOF' || { cat "$tmp/run/panic$i.err" >&2; exit 1; }
import os, sys
import jamrheo
from jamrheo import EnginePanicError, _core
venv = os.path.realpath(sys.argv[1])
where = os.path.realpath(jamrheo.__file__)
if not where.startswith(venv + os.sep):
    sys.exit(f"jamrheo imported from {where}, not from the venv {venv}")
try:
    _core._panic_for_testing("wheel_check")
except EnginePanicError:
    pass
else:
    sys.exit("a Rust panic did not surface as EnginePanicError")
print("a Rust panic surfaces as EnginePanicError: ok", flush=True)
print(f"jamrheo {jamrheo.__version__} (dem-core {jamrheo.engine_version()}) from {where}")
EOF
        python -c "import jamrheo; print(jamrheo.__version__)"

        [[ "$(command -v jamrheo)" == "$venv/bin/jamrheo" ]] || fail "jamrheo is not the venv's script"
        jamrheo run --n 200 --phi 0.55 --mu 0.5 --rate 1e-2 --strain 1 --json --no-progress \
            >"$tmp/run/out$i.json"
        python - "$tmp/run/out$i.json" <<'EOF'
import json, math, sys
with open(sys.argv[1], encoding="utf-8") as f:
    r = json.load(f)
for k in ("p", "tau"):
    v = r.get(k)
    if not (isinstance(v, float) and math.isfinite(v) and v > 0):
        sys.exit(f"jamrheo run: {k} = {v!r}, expected a finite positive number")
if r.get("n") != 200 or not r.get("steps"):
    sys.exit(f"jamrheo run: n = {r.get('n')!r}, steps = {r.get('steps')!r}")
print(f"jamrheo run: p = {r['p']:.6g} +- {r['p_err']:.2g}, tau = {r['tau']:.6g}, "
      f"{r['steps']} steps in {r['wall_s']:.2f} s")
EOF
    )
done

# ---------------------------------------------------------------- 4. report
step "done"
if [[ -n "$keep" ]]; then
    cp "$wheel" "$keep/"
    echo "kept: $keep/$name"
fi
echo "wheel: $name"
echo "size:  $(stat -c %s "$wheel") bytes ($(du -h "$wheel" | cut -f1))"
echo "wheel_check: OK in $((SECONDS - start)) s"
