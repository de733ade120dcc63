#!/usr/bin/env bash
# svla-run reads argv with the one reader, svla::Args (kernels/base/args.h; issue 15 item 5): every
# option takes `--name VALUE` or `--name=VALUE`, a missing value or a malformed number is refused
# with a message naming the option and exit status 2, and --help, -h and --features exit 0. Nothing
# here starts the executive.
set -uo pipefail
build=${SVLA_BUILD:?SVLA_BUILD}
root=${SVLA_ROOT:-$(cd "$(dirname "$0")/../.." && pwd)}
tool=$build/bin/svla-run
out=$(mktemp -d "${TMPDIR:-/tmp}/svla-run-cli.XXXXXX")
trap 'rm -rf "$out"' EXIT
passed=0 failed=0
check() {  # name, command...
    local name=$1; shift
    if "$@"; then passed=$((passed + 1)); echo "ok   $name"; else failed=$((failed + 1)); echo "FAIL $name"; fi
}
# Runs svla-run, expects exit status $1 and the text $2 in its output.
expect() {
    local status=$1 text=$2; shift 2
    "$tool" "$@" > "$out/log" 2>&1
    local got=$?
    if [[ $got -ne $status ]] || ! grep -qF -- "$text" "$out/log"; then
        echo "  exit $got (want $status); output:"; sed 's/^/    /' "$out/log"; return 1
    fi
}
if [[ ! -x $tool ]]; then echo "$tool is missing (make builds it)"; exit 1; fi
demo=$root/firmware/config/demo.yaml

check "--help prints the usage and exits 0" expect 0 "usage: svla-run" --help
check "-h prints the usage and exits 0" expect 0 "usage: svla-run" -h
check "--features says what the build has" expect 0 "local-policy: yes" --features
check "--check-config FILE validates" expect 0 "ok (role" --check-config "$demo"
check "--check-config=FILE validates" expect 0 "ok (role" "--check-config=$demo"
check "a missing value names the option" expect 2 "svla-run: --config needs a value" --config
check "a missing value after other options names the option" expect 2 "svla-run: --seconds needs a value" \
    --config "$demo" --seconds
check "a malformed --seconds is refused, not read as 0" expect 2 "svla-run: --seconds: '2s' is not a number" \
    --config "$demo" --seconds 2s
check "--seconds=inf is refused, not run forever" expect 2 "svla-run: --seconds: inf is not a finite number" \
    --config "$demo" --seconds=inf
check "an unknown option is refused" expect 2 "svla-run: unexpected argument '--colour'" --colour red
check "a stray word is refused" expect 2 "svla-run: unexpected argument 'demo.yaml'" demo.yaml
check "a flag given a value is refused" expect 2 "svla-run: unexpected argument '--quiet=1'" --quiet=1
check "no --config prints the usage and exits 2" expect 2 "usage: svla-run" --quiet
check "--plot without --out is refused" expect 2 "svla-run: --plot needs --out DIR" --plot trace.csv
echo "$passed passed, $failed failed"
[[ $failed -eq 0 ]]
