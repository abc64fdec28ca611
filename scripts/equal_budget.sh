#!/usr/bin/env bash
# Trains every row of the equal-budget comparison (issue #34, docs/results.md) one after
# another, niced, into RUNS (default /work/runs/equal). Each `giraf train` resumes from its own
# checkpoint, so running this again continues where it stopped; pause it with SIGSTOP (kill
# -STOP -- -PGID) while the test command or a timing runs.
#   scripts/equal_budget.sh [RUNS]
set -euo pipefail
cd "$(dirname "$0")/.."
RUNS=${1:-/work/runs/equal}
GIRAF=${GIRAF:-target/release/giraf}
mkdir -p "$RUNS"
for cfg in scripts/configs/equal-12000/ours.json scripts/configs/equal-12000/chois.json \
    scripts/configs/equal-12000/lingo.json scripts/configs/equal-12000/ours-seed1.json \
    scripts/configs/equal-12000/chois-seed1.json scripts/configs/equal-12000/lingo-seed1.json \
    scripts/configs/equal-6000/no-film.json scripts/configs/equal-6000/no-mixed-batches.json \
    scripts/configs/equal-6000/no-augmentation.json; do
    name=$(basename "$(dirname "$cfg")")-$(basename "$cfg" .json)
    if grep -qs 'step \([0-9]*\)/\1, last train' "$RUNS/$name.log" && [ -f "$RUNS/$name/denoiser.bpk" ]; then
        continue # finished
    fi
    echo "==> $name" >&2
    nice -n 10 "$GIRAF" train --config "$cfg" --out "$RUNS/$name" >>"$RUNS/$name.log" 2>&1
done
