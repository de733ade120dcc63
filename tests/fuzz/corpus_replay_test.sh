#!/usr/bin/env bash
# Every fuzz corpus (tests/fuzz/corpus/<name>/: seeds and regression inputs) replayed through its
# target's LLVMFuzzerTestOneInput, built with the normal compiler and a small driver
# (tests/fuzz/replay_main.cpp → $SVLA_BUILD/fuzz-replay/<name>_fuzz). One result per target; a
# crash, an uncaught exception or a sanitizer report (in a SAN= build) fails it.
set -uo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
build=${SVLA_BUILD:?SVLA_BUILD}
passed=0 failed=0
for src in "$root"/tests/fuzz/*_fuzz.cpp; do
    name=$(basename "$src" _fuzz.cpp)
    bin=$build/fuzz-replay/${name}_fuzz
    corpus=$root/tests/fuzz/corpus/$name
    if [[ ! -x $bin ]]; then
        echo "FAIL $name: $bin not built (make builds it with the tests)"; failed=$((failed + 1)); continue
    fi
    if [[ ! -d $corpus ]] || [[ -z $(ls -A "$corpus") ]]; then
        echo "FAIL $name: no seed corpus in tests/fuzz/corpus/$name/"; failed=$((failed + 1)); continue
    fi
    log=$(mktemp)
    if SVLA_ROOT=$root "$bin" "$corpus" > "$log" 2>&1; then
        echo "ok   $name: $(tail -1 "$log")"; passed=$((passed + 1))
    else
        echo "FAIL $name:"; tail -20 "$log"; failed=$((failed + 1))
    fi
    rm -f "$log"
done
echo "$passed passed, $failed failed, 0 skipped"
[[ $failed -eq 0 ]]
