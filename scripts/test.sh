#!/usr/bin/env bash
# The project's test command: lint, package the FMUs (linux64 and win64), run the Rust
# tests (the win64 binaries under Wine among them) and the third-party importer tests
# (FMPy, libcosim, fmu-manipulation-toolbox, xmllint) and the Python package's (Dask).
# Run it from any directory; it installs what is missing (Debian packages, .venv). Its last
# stage checks docs/compatibility.md against the records of the importer tests that ran.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

STAGES=()
TIMES=()
T_STAGE=0
CURRENT=""

heading() {
    CURRENT="$1"
    T_STAGE=$(date +%s)
    printf '\n==== %s ====\n' "$1"
}

done_stage() {
    local dt=$(($(date +%s) - T_STAGE))
    STAGES+=("$CURRENT")
    TIMES+=("$dt")
    printf -- '---- %s: ok (%d s)\n' "$CURRENT" "$dt"
}

summary() {
    local rc=$?
    printf '\n==== summary ====\n'
    local i
    for i in "${!STAGES[@]}"; do
        printf '  %-56s %5d s  ok\n' "${STAGES[$i]}" "${TIMES[$i]}"
    done
    if [ "$rc" -ne 0 ]; then
        printf '  %-56s %5d s  FAILED (exit %d)\n' "$CURRENT" $(($(date +%s) - T_STAGE)) "$rc"
        printf 'scripts/test.sh: FAILED in stage "%s"\n' "$CURRENT"
    else
        printf 'scripts/test.sh: all stages passed\n'
    fi
}
trap summary EXIT

as_root() {
    if [ "$(id -u)" -eq 0 ]; then
        "$@"
    elif command -v sudo >/dev/null 2>&1; then
        sudo "$@"
    else
        echo "need root (or sudo) to run: $*" >&2
        return 1
    fi
}

# ---------------------------------------------------------------------------
heading "system packages"
# libclang-dev: bindgen of fmi-sys (the `fmi` dev-dependency); libxml2-utils: xmllint;
# gcc-mingw-w64-x86-64: the linker of the win64 FMU binaries and the test driver;
# wine64, wine: run them (tests/windows.rs), unless DIFFDRIVE_SKIP_WINE=1; valgrind: the
# memcheck runs of tests/fmi_contract_valgrind.rs.
wanted=(libclang-dev libxml2-utils gcc-mingw-w64-x86-64 valgrind)
if [ "${DIFFDRIVE_SKIP_WINE:-}" != 1 ]; then
    wanted+=(wine64 wine)
fi
missing=()
for pkg in "${wanted[@]}"; do
    if ! dpkg -s "$pkg" >/dev/null 2>&1; then
        missing+=("$pkg")
    fi
done
if [ "${#missing[@]}" -gt 0 ]; then
    echo "installing: ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    as_root apt-get update
    as_root apt-get install -y "${missing[@]}"
else
    echo "installed: ${wanted[*]}"
fi
# The win64 binaries: the Rust target (rustup) and mingw's gcc; the package stage below
# builds them and fails when it cannot.
WIN_TARGET=x86_64-pc-windows-gnu
if ! [ -d "$(rustc --print sysroot)/lib/rustlib/$WIN_TARGET/lib" ]; then
    if ! command -v rustup >/dev/null 2>&1; then
        echo "the Rust target $WIN_TARGET is missing and there is no rustup to add it" >&2
        exit 1
    fi
    rustup target add "$WIN_TARGET"
fi
x86_64-w64-mingw32-gcc --version | head -n 1
if [ "${DIFFDRIVE_SKIP_WINE:-}" != 1 ]; then
    wine --version
else
    echo "DIFFDRIVE_SKIP_WINE=1: the win64 binaries are built but not run"
fi
# Where bindgen cannot find clang's own headers (stddef.h), gcc's serve; harmless elsewhere.
BINDGEN_EXTRA_CLANG_ARGS="-I$(gcc -print-file-name=include)"
export BINDGEN_EXTRA_CLANG_ARGS
echo "BINDGEN_EXTRA_CLANG_ARGS=$BINDGEN_EXTRA_CLANG_ARGS"
done_stage

# ---------------------------------------------------------------------------
heading "python venv (.venv)"
REQ=tests/python/requirements.txt
if ! [ -x .venv/bin/python ] || ! .venv/bin/python -c 'import sys' >/dev/null 2>&1; then
    rm -rf .venv
    python3 -m venv .venv
fi
# Reinstall only when requirements.txt changed since the last install.
req_sum="$(sha256sum "$REQ" | cut -d' ' -f1)"
if [ "$(cat .venv/.requirements.sha256 2>/dev/null || true)" != "$req_sum" ]; then
    .venv/bin/python -m pip install --quiet -r "$REQ"
    echo "$req_sum" >.venv/.requirements.sha256
fi
.venv/bin/python -m pip list 2>/dev/null | grep -iE '^(fmpy|libcosimpy|fmu.manipulation.toolbox|pytest|numpy|scipy|pandas|dask|distributed|maturin) '
done_stage

# ---------------------------------------------------------------------------
heading "cargo fmt --check"
cargo fmt --all --check
done_stage

# ---------------------------------------------------------------------------
heading "cargo clippy --all-targets -- -D warnings"
cargo clippy --all-targets -- -D warnings
done_stage

# ---------------------------------------------------------------------------
heading "cargo run --release -- package (linux64, win64)"
# The committed descriptions must be current: package rewrites a stale one, which a clean
# checkout then shows as a change.
dirty_before="$(git status --porcelain -- modelDescription 2>/dev/null || true)"
# Every platform this machine can build; a missing win64 toolchain is an error here.
DIFFDRIVE_PLATFORMS=linux64,win64 cargo run --release -- package
if [ -z "$dirty_before" ] && ! git diff --quiet -- modelDescription 2>/dev/null; then
    git diff --stat -- modelDescription
    echo "modelDescription/ was stale (package rewrote the files above): commit them" >&2
    exit 1
fi
done_stage

# ---------------------------------------------------------------------------
heading "pip install ./python (diffdrive with the packaged FMUs)"
# pip builds a local directory anew on every install (maturin, the release profile of
# this target directory), so the installed package is current with the sources and with
# python/diffdrive/data/, which the package stage refreshed. Without build isolation,
# the build backend is the maturin pinned in requirements.txt (its script on PATH).
PATH="$ROOT/.venv/bin:$PATH" .venv/bin/python -m pip install --quiet --no-build-isolation ./python
.venv/bin/python -c 'import diffdrive; print("diffdrive", diffdrive.__version__, diffdrive.ssp_path("pi_loop"))'
done_stage

# ---------------------------------------------------------------------------
heading "cargo test --release"
# The records of docs/compatibility.md come from this run's passing tests only.
TARGET="${CARGO_TARGET_DIR:-$ROOT/target}"
case "$TARGET" in /*) ;; *) TARGET="$ROOT/$TARGET" ;; esac
rm -rf "$TARGET/compatibility/runs"
cargo test --release
done_stage

# ---------------------------------------------------------------------------
heading "pytest tests/python (importers, diffdrive on Dask)"
.venv/bin/python -m pytest tests/python -q
done_stage

# ---------------------------------------------------------------------------
heading "docs/compatibility.md against this run's records"
# The page lists what the tests above ran and passed; it fails here when it differs
# (after a change: python3 scripts/compatibility.py write, and commit the page).
if [ "${DIFFDRIVE_SKIP_WINE:-}" = 1 ]; then
    python3 scripts/compatibility.py check --ignore Wine
else
    python3 scripts/compatibility.py check
fi
done_stage
