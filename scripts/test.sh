#!/usr/bin/env bash
# The one test command of rrfit: bash scripts/test.sh
#
# 1. Makes sure a Vulkan driver is there (on Debian, Mesa's lavapipe CPU driver from
#    mesa-vulkan-drivers), so the GPU code has an adapter even on a machine without a GPU.
# 2. Makes sure rustfmt and clippy are installed (rustup components).
# 3. Logs the Vulkan adapter, then runs, stopping at the first failure:
#    cargo fmt --check, cargo test (the doctests, then all targets), runs the library examples
#    (examples/*.rs), installs the Python package into a virtual environment
#    (target/python-venv) with `pip install .`, builds the headless CLI (--no-default-features),
#    and runs the Python tests (pytest, python/tests) and example (examples/python/fit_nist.py).
#    Every build of the workspace's crates runs clippy's lints with -D warnings (the same as
#    `cargo clippy --all-targets -- -D warnings`, for the headless build and the Python module
#    too).
#
# RRFIT_REQUIRE_GPU (set to 1 by CI, see .ci/run) is passed through to the tests unchanged: with
# it, tests that need a GPU adapter fail instead of being skipped when none is found. Without
# it, each skipping test records itself in the file RRFIT_GPU_SKIP_LOG names (set here), and the
# run ends with one line saying how many GPU tests were skipped and why.
set -euo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")/.."

log() { printf '== %s\n' "$*"; }
warn() { printf 'warning: %s\n' "$*" >&2; }

# ----- Vulkan driver ------------------------------------------------------------------------

# Any ICD manifest counts (lavapipe's is lvp_icd.*.json).
have_vulkan_icd() {
    local dir f
    for dir in /usr/share/vulkan/icd.d /etc/vulkan/icd.d; do
        for f in "$dir"/*.json; do
            [ -e "$f" ] && return 0
        done
    done
    return 1
}

vulkan_ok() {
    have_vulkan_icd || return 1
    # Where vulkaninfo exists, it has the last word: a manifest without a working driver fails.
    if command -v vulkaninfo >/dev/null 2>&1; then
        vulkaninfo --summary >/dev/null 2>&1 || return 1
    fi
    return 0
}

# Temporary files and folders made here, removed on exit.
cleanup=()
trap 'rm -rf "${cleanup[@]}"' EXIT

# XDG_RUNTIME_DIR unset makes Mesa print "error: XDG_RUNTIME_DIR is invalid or not set".
if [ -z "${XDG_RUNTIME_DIR:-}" ]; then
    XDG_RUNTIME_DIR="$(mktemp -d "${TMPDIR:-/tmp}/rrfit-xdg.XXXXXX")"
    chmod 700 "$XDG_RUNTIME_DIR"
    export XDG_RUNTIME_DIR
    cleanup+=("$XDG_RUNTIME_DIR")
fi

# Tests skipped for want of a GPU adapter append "test name<TAB>reason" here (tests/common).
RRFIT_GPU_SKIP_LOG="$(mktemp "${TMPDIR:-/tmp}/rrfit-gpu-skips.XXXXXX")"
export RRFIT_GPU_SKIP_LOG
cleanup+=("$RRFIT_GPU_SKIP_LOG")
tests_ran=0

# The last line of a run that reached the tests: how many GPU tests were skipped, and why.
gpu_skip_summary() {
    [ "$tests_ran" = 1 ] || return 0
    local n reasons
    n="$(cut -f1 "$RRFIT_GPU_SKIP_LOG" | sort -u | wc -l)"
    if [ "$n" -eq 0 ]; then
        log "GPU tests: none skipped"
    else
        reasons="$(cut -f2- "$RRFIT_GPU_SKIP_LOG" | sort -u | paste -sd ';' - | sed 's/;/; /g')"
        log "GPU tests: $n skipped: $reasons (RRFIT_REQUIRE_GPU=1 makes them fail)"
    fi
}
trap 'gpu_skip_summary; rm -rf "${cleanup[@]}"' EXIT

install_vulkan_driver() {
    if ! command -v apt-get >/dev/null 2>&1; then
        warn "no Vulkan driver found and no apt-get: install a Vulkan driver (Mesa lavapipe) by hand"
        return 1
    fi
    local sudo=()
    if [ "$(id -u)" -ne 0 ]; then
        if command -v sudo >/dev/null 2>&1; then
            sudo=(sudo)
        else
            warn "no Vulkan driver found; installing mesa-vulkan-drivers needs root or sudo"
            return 1
        fi
    fi
    log "installing mesa-vulkan-drivers (Vulkan driver lavapipe)"
    "${sudo[@]}" apt-get update &&
        "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y mesa-vulkan-drivers
}

if ! vulkan_ok; then
    if ! install_vulkan_driver; then
        # With a driver manifest present the GPU tests themselves tell whether it works.
        if [ "${RRFIT_REQUIRE_GPU:-}" = 1 ] && ! have_vulkan_icd; then
            echo "error: RRFIT_REQUIRE_GPU=1 but no Vulkan driver could be installed" >&2
            exit 1
        fi
        warn "could not install mesa-vulkan-drivers: GPU tests may be skipped or fail"
    fi
fi

# ----- Rust toolchain components ------------------------------------------------------------

if ! command -v cargo >/dev/null 2>&1 && [ -f "$HOME/.cargo/env" ]; then
    # shellcheck disable=SC1091
    . "$HOME/.cargo/env"
fi
if ! command -v cargo >/dev/null 2>&1; then
    echo "error: cargo not found: install Rust with rustup (https://rustup.rs), then rerun" >&2
    exit 1
fi
missing=()
cargo fmt --version >/dev/null 2>&1 || missing+=(rustfmt)
cargo clippy --version >/dev/null 2>&1 || missing+=(clippy)
if [ "${#missing[@]}" -gt 0 ]; then
    if ! command -v rustup >/dev/null 2>&1; then
        echo "error: ${missing[*]} missing and no rustup to install them" >&2
        exit 1
    fi
    log "rustup component add ${missing[*]}"
    rustup component add "${missing[@]}"
fi

# ----- adapter log --------------------------------------------------------------------------

log "Vulkan adapter"
if command -v vulkaninfo >/dev/null 2>&1; then
    # Only the device lines; a failure here is reported, not fatal (the tests decide).
    vulkaninfo --summary 2>/dev/null |
        grep -E '^\s*(GPU[0-9]+:|apiVersion|driverName|driverInfo|deviceType|deviceName)' ||
        warn "vulkaninfo --summary failed"
else
    echo "(vulkaninfo not installed: skipped; apt-get install vulkan-tools to see it)"
fi
log "RRFIT_REQUIRE_GPU=${RRFIT_REQUIRE_GPU:-} WGPU_BACKEND=${WGPU_BACKEND:-} WGPU_ADAPTER_NAME=${WGPU_ADAPTER_NAME:-}"

# ----- checks -------------------------------------------------------------------------------

# A run from a clean clone writes about 3.4 GB under target/ (bench/README.md, "Disk"), and the
# crates it downloads come on top: a nearly full disk is said here, not found by a build's
# "No space left on device" minutes later.
need_mb=5000
read -r free_mb mount < <(df -Pm . | awk 'NR == 2 { print $4, $6 }')
log "disk: ${free_mb} MB free here (a run from a clean clone needs about ${need_mb} MB)"
if [ "${free_mb:-0}" -lt "$need_mb" ]; then
    warn "only ${free_mb} MB free on ${mount}: the builds may run out of space"
fi
# Incremental compilation only pays off on a rebuild, which a clean clone on CI never does; off,
# it leaves out about 0.8 GB of incremental state.
if [ -n "${CI:-}" ]; then
    export CARGO_INCREMENTAL=0
fi

log "cargo fmt --all --check"
cargo fmt --all --check

# Clippy's lints (-D warnings) run inside the builds below: clippy-driver compiles the
# workspace's own crates, as `cargo clippy` has it do, but with code generation, so the
# dependencies are compiled once for the tests instead of a second time in check mode.
# RUSTC_WORKSPACE_WRAPPER wraps workspace members only; the dependencies' builds are the same
# as without it (bench/README.md, "Build").
clippy_driver="$(rustup which clippy-driver 2>/dev/null || command -v clippy-driver || true)"
if [ -z "$clippy_driver" ]; then
    echo "error: clippy-driver not found (rustup component add clippy)" >&2
    exit 1
fi
export RUSTC_WORKSPACE_WRAPPER="$clippy_driver"
# The arguments `cargo clippy -- -D warnings` passes to clippy-driver, in its own encoding.
export CLIPPY_ARGS="-D__CLIPPY_HACKERY__warnings__CLIPPY_HACKERY__"

# Doctests first: their "running 0 tests" (while there are none) must not be the last word.
log "cargo test --doc (with clippy -D warnings)"
tests_ran=1
cargo test --doc

log "cargo test --all-targets (with clippy -D warnings on every target)"
cargo test --all-targets

# The library examples, on the test profile's build above (their output is checked for rows).
run_example() {
    local out
    out="$(cargo run -q --profile test --example "$@")"
    if [ "$(printf '%s\n' "$out" | wc -l)" -lt 3 ]; then
        echo "error: example $1 printed less than a table: $out" >&2
        return 1
    fi
}
log "examples: fit_file, batch_fit, eval_grid"
run_example fit_file
run_example batch_fit examples/data/glossy_paint_rr_abc.csv examples/data/polished_metal_rr_gauss.csv
for model in rr classic priest-germer; do
    run_example eval_grid "$model"
done

# ----- Python package -------------------------------------------------------------------------

# A virtual environment with the test requirements (python3-venv from apt where it is missing).
python_venv() {
    local venv=target/python-venv
    if [ ! -x "$venv/bin/python" ]; then
        if ! python3 -m venv "$venv" 2>/dev/null; then
            rm -rf "$venv"
            command -v apt-get >/dev/null 2>&1 || {
                echo "error: python3 -m venv failed and no apt-get to install python3-venv" >&2
                return 1
            }
            log "installing python3-venv"
            apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y python3-venv
            python3 -m venv "$venv"
        fi
    fi
    "$venv/bin/pip" install -q --no-cache-dir -r python/requirements-test.txt
}

log "Python package: pip install . (with clippy -D warnings on the module and the headless library)"
python_venv
MATURIN_PEP517_ARGS="--profile python-test" \
    target/python-venv/bin/pip install -q --no-cache-dir --force-reinstall --no-deps .
# The headless CLI (no viewer): built beside the module, so that its dependencies' features are
# the module's and it reuses the build above.
log "cargo build --no-default-features -p rrfit -p rrfit-python (with clippy -D warnings)"
cargo build -q --profile python-test --no-default-features -p rrfit -p rrfit-python --lib --bins
log "pytest python/tests"
RRFIT_BIN=target/debug/rrfit target/python-venv/bin/python -m pytest -q python/tests
log "example: examples/python/fit_nist.py"
py_out="$(mktemp -d "${TMPDIR:-/tmp}/rrfit-py.XXXXXX")"
cleanup+=("$py_out")
target/python-venv/bin/python examples/python/fit_nist.py --out "$py_out/fit_nist.png"
[ -s "$py_out/fit_nist.png" ] || { echo "error: the Python example wrote no figure" >&2; exit 1; }

gpu_skip_summary
tests_ran=0 # said once; the exit trap says it only for a run that failed in the tests
log "all checks passed"
