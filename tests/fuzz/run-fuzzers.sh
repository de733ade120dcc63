#!/usr/bin/env bash
# Runs every fuzz target of a fuzz build for SECONDS each, on a copy of its seed corpus
# (tests/fuzz/corpus/<name>/). Fails when any target finds a crash, leak or sanitizer report; the
# reproducer is kept in BUILD/crashes/<name>/.
#   tests/fuzz/run-fuzzers.sh BUILD SECONDS [NAME...]
set -uo pipefail
build=${1:?build dir}; seconds=${2:?seconds}; shift 2
root=$(cd "$(dirname "$0")/../.." && pwd)
names=("$@")
if [[ ${#names[@]} -eq 0 ]]; then
    for f in "$build"/fuzz/*_fuzz; do [[ -x $f ]] && names+=("$(basename "$f" _fuzz)"); done
fi
failed=0 passed=0
for name in "${names[@]}"; do
    bin=$build/fuzz/${name}_fuzz
    work=$build/fuzz-corpus/$name crashes=$build/crashes/$name
    mkdir -p "$work" "$crashes"
    [[ -d $root/tests/fuzz/corpus/$name ]] && cp -n "$root"/tests/fuzz/corpus/"$name"/* "$work"/ 2>/dev/null
    echo "== fuzz $name for ${seconds}s"
    if SVLA_ROOT=$root "$bin" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
            -artifact_prefix="$crashes/" -print_final_stats=1 "$work" > "$build/fuzz-$name.log" 2>&1; then
        grep -E 'stat::number_of_executed_units|#[0-9]+.*DONE' "$build/fuzz-$name.log" | tail -2
        passed=$((passed + 1))
    else
        echo "FAIL: $name — see $build/fuzz-$name.log and $crashes/"
        tail -30 "$build/fuzz-$name.log"
        failed=$((failed + 1))
    fi
done
echo "$passed passed, $failed failed"
[[ $failed -eq 0 ]]
