# Sourced by the command-line tests (tests/firmware/run_cli_test.sh, tests/hal/arm/bringup_guards_test.sh):
# `check NAME COMMAND...` counts a passed or failed check; `expect STATUS TEXT ARGS...` runs "$tool" ARGS
# and wants exit status STATUS and TEXT in its output. The caller sets $tool and $out (a scratch folder).
passed=0 failed=0
check() {  # name, command...
    local name=$1; shift
    if "$@"; then passed=$((passed + 1)); echo "ok   $name"; else failed=$((failed + 1)); echo "FAIL $name"; fi
}
expect() {
    local status=$1 text=$2; shift 2
    "$tool" "$@" > "$out/log" 2>&1
    local got=$?
    if [[ $got -ne $status ]] || ! grep -qF -- "$text" "$out/log"; then
        echo "  exit $got (want $status); output:"; sed 's/^/    /' "$out/log"; return 1
    fi
}
