#!/usr/bin/env bash
# Scores every finished row of the equal-budget comparison (issue #34; trained by
# scripts/equal_budget.sh into RUNS) with the paper's protocol on the corpus's test split, each
# row twice: decoded as the product decodes (coupling, reach, follow) and as the network's own
# output (`+network`), so the decoder cannot hide differences between the networks. Rows are
# appended to RUNS/results/results.json as they finish,
# and docs/results-equal-budget.md is rendered from it, with paired differences against ours.
# A row already in results.json is skipped unless RESCORE=1.
#   [SEQUENCES=160] [STEPS=25] scripts/equal_budget_eval.sh [RUNS] [CORPUS]
# Niced; stop the trainer first (kill -STOP -- -PGID): both want the two cores.
set -euo pipefail
cd "$(dirname "$0")/.."
RUNS=${1:-/work/runs/equal}
DATA=${2:-/work/data/corpus20}
GIRAF=${GIRAF:-target/release/giraf}
OUT="$RUNS/results"
MD=docs/results-equal-budget.md
# The protocol's settings, the same for every row. The whole test split (342 sequences with an
# object in corpus20, up to 8 windows each) at 50 steps is about half an hour per method on the
# two cores, an hour per row scored both ways: by default 160 sequences spread evenly over the
# split (the held-out closet among them) at 25 steps.
SEQUENCES=${SEQUENCES:-160}
STEPS=${STEPS:-25}
PROTOCOL=(--data "$DATA" --split test --samples 1 --steps "$STEPS" --max-sequences "$SEQUENCES"
    --out "$OUT" --results-md "$MD")
finished() {
    grep -qs 'step \([0-9]*\)/\1, last train' "$RUNS/$1.log" && [ -f "$RUNS/$1/denoiser.bpk" ]
}
# Ours first: every other row is paired against it.
if ! finished equal-12000-ours; then
    echo "equal-12000-ours has not finished training: nothing to compare against" >&2
    exit 1
fi
append=()
for name in equal-12000-ours equal-12000-chois equal-12000-lingo equal-12000-ours-seed1 \
    equal-12000-chois-seed1 equal-12000-lingo-seed1 equal-6000-no-film \
    equal-6000-no-mixed-batches equal-6000-no-augmentation; do
    if ! finished "$name"; then
        echo "skip $name: not finished" >&2
        continue
    fi
    dir="$RUNS/$name"
    row=${name#equal-}
    row=${row#12000-}
    row=${row#6000-}
    if [ -z "${RESCORE:-}" ] && [ -f "$OUT/results.json" ] && python3 -c '
import json, sys
names = [m["method"] for m in json.load(open(sys.argv[1]))["methods"]]
sys.exit(0 if sys.argv[2] in names and sys.argv[2] + "-net" in names else 1)' "$OUT/results.json" "$row"; then
        echo "skip $row: already scored (RESCORE=1 scores it again)" >&2
        append=(--append)
        continue
    fi
    echo "==> $row" >&2
    nice -n 10 "$GIRAF" eval "${PROTOCOL[@]}" "${append[@]}" \
        --methods "$row=$dir,$row-net=$dir+network" --reference ours,ours-net
    append=(--append)
done
# DNO on a fixed subset (24 test sequences spread over the split): ours with and without it.
if [ -z "${RESCORE:-}" ] && [ -f "$RUNS/results-dno/results.json" ]; then
    echo "skip DNO: already scored (RESCORE=1 scores it again)" >&2
    exit 0
fi
echo "==> DNO" >&2
nice -n 10 "$GIRAF" eval --data "$DATA" --split test --samples 1 --steps "$STEPS" --max-sequences 24 \
    --out "$RUNS/results-dno" --results-md docs/results-equal-budget-dno.md \
    --methods "ours=$RUNS/equal-12000-ours,ours-dno=$RUNS/equal-12000-ours+dno" --reference ours
