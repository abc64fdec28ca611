#!/usr/bin/env bash
# Coverage-guided fuzzing of every decoder of outside bytes (giraf::fuzz::TARGETS) with
# cargo-fuzz and libFuzzer on the nightly toolchain. docs/reliability.md records the runs.
#
#   scripts/fuzz.sh [--time SECONDS] [--runs N] [TARGET ...]     (default: every target, 600 s)
#
# Each target's corpus grows in fuzz/corpus/<target>/ (not committed) from its seeds:
# fuzz/seeds/<target>/, the repo files listed in fuzz/repo-seeds.txt and the regression inputs
# in fuzz/regressions/<target>/. A failing input lands in fuzz/artifacts/<target>/; fix the
# bug, then copy the input into fuzz/regressions/<target>/ so the test command replays it.
# Limits per input: 1 s (-timeout), one allocation ≤ 1 GiB (giraf::fuzz::LimitedAllocator),
# RSS ≤ 1.5 GiB (-rss_limit_mb). The summary table goes to fuzz/logs/summary.md.
set -euo pipefail
cd "$(dirname "$0")/.."

time_s=600
runs=0
targets=()
while [ $# -gt 0 ]; do
    case "$1" in
        --time) time_s="$2"; shift 2 ;;
        --runs) runs="$2"; shift 2 ;;
        -h|--help) sed -n '2,14p' "$0"; exit 0 ;;
        *) targets+=("$1"); shift ;;
    esac
done
if [ ${#targets[@]} -eq 0 ]; then
    mapfile -t targets < <(ls fuzz/fuzz_targets | sed 's/\.rs$//')
fi

if ! rustup toolchain list | grep -q '^nightly'; then
    rustup toolchain install nightly --profile minimal
fi
if ! cargo fuzz --version >/dev/null 2>&1; then
    cargo install cargo-fuzz --locked --version 0.13.2
fi

# -a: debug assertions and overflow checks on, as in the test command's debug build.
# -s none: no sanitizer (all decoders are safe Rust; LimitedAllocator stands in for ASan's
# malloc limit).
flags=(-a -s none)
(cd fuzz && cargo +nightly fuzz build "${flags[@]}")

mkdir -p fuzz/logs
summary=fuzz/logs/summary.md
{
    echo "| target | seconds | executions | exec/s | coverage (edges) | features | corpus | failures |"
    echo "| --- | --- | --- | --- | --- | --- | --- | --- |"
} > "$summary"

for t in "${targets[@]}"; do
    corpus="fuzz/corpus/$t"
    mkdir -p "$corpus" "fuzz/artifacts/$t"
    [ -d "fuzz/seeds/$t" ] && cp -n "fuzz/seeds/$t"/* "$corpus"/ 2>/dev/null || true
    [ -d "fuzz/regressions/$t" ] && cp -n "fuzz/regressions/$t"/* "$corpus"/ 2>/dev/null || true
    while read -r target path; do
        [ "$target" = "$t" ] && cp -n "$path" "$corpus/repo-$(basename "$path")"
    done < <(grep -v '^#' fuzz/repo-seeds.txt | grep -v '^$')
    # libFuzzer's default -max_len is the largest seed; mutations may grow inputs 2x past it.
    largest=$(find "$corpus" -type f -printf '%s\n' | sort -n | tail -1)
    max_len=$(( largest * 2 > 4096 ? largest * 2 : 4096 ))
    log="fuzz/logs/$t.log"
    echo "== $t: ${time_s} s (max_len $max_len)"
    started=$(date +%s)
    set +e
    (cd fuzz && cargo +nightly fuzz run "${flags[@]}" "$t" "corpus/$t" -- \
        -max_total_time="$time_s" -runs="$([ "$runs" -gt 0 ] && echo "$runs" || echo -1)" \
        -timeout=1 -rss_limit_mb=1536 -max_len="$max_len" -print_final_stats=1 \
        -artifact_prefix="artifacts/$t/" -close_fd_mask=1) > "$log" 2>&1
    rc=$?
    set -e
    took=$(( $(date +%s) - started ))
    execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1)
    rate=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1)
    last=$(grep -E '^#[0-9]+' "$log" | tail -1)
    cov=$(echo "$last" | grep -o 'cov: [0-9]*' | grep -o '[0-9]*' || true)
    ft=$(echo "$last" | grep -o 'ft: [0-9]*' | grep -o '[0-9]*' || true)
    files=$(find "$corpus" -type f | wc -l)
    failures=$(find "fuzz/artifacts/$t" -type f | wc -l)
    echo "| $t | $took | ${execs:-?} | ${rate:-?} | ${cov:-?} | ${ft:-?} | $files | $failures |" >> "$summary"
    echo "   rc $rc, ${execs:-?} executions, cov ${cov:-?}, failures $failures (log $log)"
    if [ "$rc" -ne 0 ]; then
        grep -E 'panicked|ERROR|SUMMARY|==giraf-fuzz==' "$log" | head -5 || true
    fi
done
echo
cat "$summary"
