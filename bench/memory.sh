#!/usr/bin/env bash
# Peak memory of loading a large input (issue 18, fault cases): writes a synthetic in-plane
# file of about ROWS rows with `rrfit synth` (ss and pp), then runs `rrfit scenes` on it under
# GNU time and prints rows, file size, peak RSS and bytes per row.
#
#   bash bench/memory.sh [ROWS] [BINARY]     (default 10000000, target/release/rrfit)
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
rows="${1:-10000000}"
bin="${2:-target/release/rrfit}"
[ -x "$bin" ] || { echo "error: $bin not found: cargo build --release" >&2; exit 1; }
[ -x /usr/bin/time ] || { echo "error: GNU time (/usr/bin/time) is needed: apt-get install time" >&2; exit 1; }
dir="$(mktemp -d "${TMPDIR:-/tmp}/rrfit-mem.XXXXXX")"
trap 'rm -rf "$dir"' EXIT
# 297 incident angles x 2 channels x N scattering angles.
n_ts=$(( (rows + 593) / 594 ))
step=$(python3 -c "print(f'{178 / ($n_ts - 1):.6g}')")
"$bin" synth --params rho_d=0.05,rho_s=2,s=0.15,q=2.5,n=1.6,kappa=0.05 \
    --theta-i 0:88.8:0.3 --theta-s="-89:89:$step" --channels ss,pp --out "$dir/big.csv" \
    >/dev/null 2>"$dir/synth.log" || { cat "$dir/synth.log" >&2; exit 1; }
lines=$(( $(wc -l < "$dir/big.csv") - 1 ))
size=$(stat -c %s "$dir/big.csv")
/usr/bin/time -f '%M %e' -o "$dir/time" "$bin" scenes "$dir/big.csv" >/dev/null
read -r kb secs < "$dir/time"
python3 - "$lines" "$size" "$kb" "$secs" <<'PY'
import sys
rows, size, kb, secs = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4])
print(f"rows {rows}, file {size / 1e6:.0f} MB, rrfit scenes: peak RSS {kb / 1024:.0f} MiB "
      f"({kb * 1024 / rows:.0f} bytes a row), {secs:.1f} s")
PY
