#!/usr/bin/env bash
# The device benchmark: on a machine with a real GPU, the GPU path against the CPU twin on the
# same machine, in one run, written as one JSON (default device-bench.json), in under 5 minutes:
#
#   1. search throughput (`rrfit bench`, glossy paint ss, 684 points) at 2^16 .. 2^22
#      candidates: the GPU at every size, the CPU twin up to 2^18 (its rate per evaluation does
#      not depend on the size; above that it alone would take minutes);
#   2. one full fit (`rrfit fit`, glossy paint pp, per-angle and 'all') with --backend gpu and
#      --backend cpu: wall time, fit time and delta of each fit;
#   3. a study of the four bundled in-plane files (`rrfit study`) on each backend: fits per second.
#
#   bash bench/device.sh [OUT.json]
#
# RRFIT_BIN: the binary (default target/release/rrfit, built with cargo if missing);
# RRFIT_DEVICE_MAX_BITS: the largest search, 2^N candidates (default 22).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

out="${1:-device-bench.json}"
bin="${RRFIT_BIN:-target/release/rrfit}"
max_bits="${RRFIT_DEVICE_MAX_BITS:-22}"
cpu_max_bits=18
data=examples/data
files=("$data/glossy_paint_rr_abc.csv" "$data/polished_metal_rr_gauss.csv"
    "$data/rough_dielectric_facet_cauchy.csv" "$data/nist_ptfe_inplane.csv")

if [ ! -x "$bin" ]; then
    echo "== building $bin (cargo build --release --no-default-features)"
    cargo build --release --no-default-features
fi
work="$(mktemp -d "${TMPDIR:-/tmp}/rrfit-device.XXXXXX")"
trap 'rm -rf "$work"' EXIT

now() { date +%s.%N; }
seconds() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.3f", b - a }'; }

echo "== search throughput, 2^16 .. 2^$max_bits candidates"
bench=()
for bits in $(seq 16 "$max_bits"); do
    n=$((1 << bits))
    extra=()
    [ "$bits" -gt "$cpu_max_bits" ] && extra=(--gpu-only)
    "$bin" bench --candidates "$n" "${extra[@]}" --json "$work/bench$bits.json" | sed 's/^/   /'
    bench+=("$(cat "$work/bench$bits.json")")
done

# One `rrfit fit` on each backend: its report, and the process's wall time.
fit_on() {
    local backend="$1" t0 t1
    t0="$(now)"
    "$bin" fit --backend "$backend" --quiet --json "$work/fit-$backend.json" >/dev/null
    t1="$(now)"
    printf '{"backend": "%s", "wall_s": %s, "report": %s}' "$backend" "$(seconds "$t0" "$t1")" \
        "$(cat "$work/fit-$backend.json")"
}
echo "== one full fit (glossy paint pp) on the GPU and on the CPU twin"
fit_gpu="$(fit_on gpu)"
fit_cpu="$(fit_on cpu)"

# One `rrfit study` of the bundled files on each backend: its report.json's time section.
study_on() {
    local backend="$1" t0 t1
    t0="$(now)"
    "$bin" study --backend "$backend" --quiet --out "$work/study-$backend" "${files[@]}" \
        >/dev/null 2>"$work/study-$backend.log"
    t1="$(now)"
    printf '{"backend": "%s", "wall_s": %s, "report": %s}' "$backend" "$(seconds "$t0" "$t1")" \
        "$(cat "$work/study-$backend/report.json")"
}
echo "== a study of the four bundled in-plane files on the GPU and on the CPU twin"
study_gpu="$(study_on gpu)"
study_cpu="$(study_on cpu)"

joined="$(printf '%s,' "${bench[@]}")"
{
    printf '{"rrfit_device_bench": 1, "date": "%s", "host": "%s", "cpus": %s,\n' \
        "$(date -u +%Y-%m-%dT%H:%M:%SZ)" "$(hostname)" "$(nproc)"
    printf ' "binary": "%s",\n' "$bin"
    printf ' "bench": [%s],\n' "${joined%,}"
    printf ' "fit": [%s, %s],\n' "$fit_gpu" "$fit_cpu"
    printf ' "study": [%s, %s]}\n' "$study_gpu" "$study_cpu"
} > "$work/all.json"
mv "$work/all.json" "$out"

# The summary: the figures a reader wants first.
summarize() {
    python3 - "$out" <<'PY'
import json, math, sys
d = json.load(open(sys.argv[1]))
for b in d["bench"]:
    cpu = b["cpu"]["evals_per_s"]
    print(f"search 2^{round(math.log2(b['candidates']))}: gpu {b['gpu']['evals_per_s']:.3e}/s"
          + (f", cpu {cpu:.3e}/s ({b['cpu'].get('lanes', '?')} lanes), "
             f"ratio {b['gpu']['evals_per_s'] / cpu:.1f}" if cpu else ""))
for f in d["fit"]:
    fits = f["report"]["fits"]
    print(f"fit on {f['backend']}: wall {f['wall_s']} s, fits {sum(x['time_s'] for x in fits):.3f} s, "
          f"'all' delta {[x['log_error'] for x in fits if x['label'] == 'all'][0]:.6f}")
for s in d["study"]:
    t = s["report"]["time"]
    print(f"study on {s['backend']}: {t['n_fits']} fits in {s['wall_s']} s wall, "
          f"{t['n_fits'] / float(s['wall_s']):.2f} fits/s")
PY
}
command -v python3 >/dev/null 2>&1 && summarize || true
echo "wrote $out"
