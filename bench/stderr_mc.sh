#!/usr/bin/env bash
# Monte Carlo check of rrfit's standard errors through the CLI (issue 18, item 5):
#   bash bench/stderr_mc.sh [SEEDS[,SEEDS...]] [RRFIT_BINARY]
# For seeds 1..max(SEEDS) (default 30,60) it synthesizes the pp scene
#   rrfit synth --params rho_d=0.05,rho_s=2,s=0.15,q=2.5,n=1.6,kappa=0.05 \
#       --theta-i 20,40,60 --theta-s=-80:85:1 --noise 0.05 --channels pp --seed S
# fits it ('all' fit, default options), and prints for seeds 1..SEEDS, for each SEEDS given,
# per parameter the spread (sample standard
# deviation) of the fitted values, the median reported stderr and their ratio. A ratio near 1
# means the stderr describes the estimator; least squares' formula gives about 1.25 here
# (sqrt(pi / 2): the fit is a least-absolute-deviation estimate).
set -euo pipefail

counts=${1:-30,60}
seeds=$(tr ',' '\n' <<<"$counts" | sort -n | tail -1)
bin=${2:-target/release/rrfit}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

for s in $(seq 1 "$seeds"); do
    "$bin" synth --params rho_d=0.05,rho_s=2,s=0.15,q=2.5,n=1.6,kappa=0.05 \
        --theta-i 20,40,60 --theta-s=-80:85:1 --noise 0.05 --channels pp --seed "$s" \
        --out "$work/s$s.csv" 2>/dev/null
    "$bin" fit "$work/s$s.csv" --mode all --quiet --json "$work/s$s.json" >/dev/null
done

python3 - "$work" "$counts" <<'EOF'
import json, statistics, sys
work, counts = sys.argv[1], [int(c) for c in sys.argv[2].split(",")]
all_fits = [json.load(open(f"{work}/s{s}.json"))["fits"][-1] for s in range(1, max(counts) + 1)]
assert all(f["label"] == "all" for f in all_fits)
for seeds in counts:
    fits = all_fits[:seeds]
    method = fits[0].get("stderr_method", "least-squares (not recorded)")
    print(f"{seeds} seeds, stderr_method {method}")
    print(f"{'param':6} {'spread':>10} {'median se':>10} {'ratio':>6}")
    for name in ["rho_d", "rho_s", "s", "q", "n", "kappa"]:
        v = [f["params"][name] for f in fits]
        se = [f["stderr"][name] for f in fits if f["stderr"].get(name) is not None]
        if len(se) < len(fits):
            print(f"{name:6} stderr missing in {len(fits) - len(se)} fits")
            continue
        sd, med = statistics.stdev(v), statistics.median(se)
        print(f"{name:6} {sd:10.3e} {med:10.3e} {sd / med:6.3f}")
EOF
