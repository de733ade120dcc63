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
source "$root/tests/support/cli_check.sh"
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
