#!/usr/bin/env bash
# Runs every svla test and ends with exactly one line: "N passed, N failed, N skipped".
#
#   tests/run.sh BUILD_DIR [--only SUBSTRING]... [--jobs N] [--gtest-only]
#
# Two kinds of test:
#  * GoogleTest binaries, BUILD_DIR/tests/**/*_test; each test case counts once.
#  * Scripts, tests/**/*_test.sh, run with SVLA_BUILD=BUILD_DIR. A script that prints a line
#    "N passed, N failed[, N skipped]" is counted by it; otherwise its exit status counts once
#    (0 pass, 77 skip, anything else fail).
# For a cross build (BUILD_DIR/.arch names a foreign architecture) the GoogleTest binaries run
# under qemu-user once per CPU model in QEMU_CPUS, and scripts run only if they are marked
# "# svla-test: cross" in their first lines; a GoogleTest source marked "svla-test: cross-first-cpu"
# runs on the first CPU model only.
# --gtest-only leaves the scripts out (make SAN=thread test: the sanitized binaries only).
# TSAN_OPTIONS (unless set) names tools/tsan/suppressions.txt, for a ThreadSanitizer build; a race
# report makes the binary exit non-zero (66), counted as a failure.
# Full logs go to BUILD_DIR/test-logs/; the tail of each failing log is printed.
set -uo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
build=${1:?usage: tests/run.sh BUILD_DIR [--only SUBSTRING]... [--jobs N] [--gtest-only]}
shift
only=()
jobs=$(nproc)
scripts=1
while [[ $# -gt 0 ]]; do
    case $1 in
        --only) only+=("$2"); shift 2 ;;
        --jobs) jobs=$2; shift 2 ;;
        --gtest-only) scripts=0; shift ;;
        *) echo "tests/run.sh: unknown argument $1" >&2; exit 2 ;;
    esac
done
build=$(cd "$build" && pwd)
logs=$build/test-logs
rm -rf "$logs"; mkdir -p "$logs"

arch=$(cat "$build/.arch" 2>/dev/null || uname -m)
cross=0; [[ $arch != "$(uname -m)" ]] && cross=1
qemu_cpus=${QEMU_CPUS:-max}
export TSAN_OPTIONS=${TSAN_OPTIONS:-suppressions=$root/tools/tsan/suppressions.txt second_deadlock_stack=1}

selected() {
    [[ ${#only[@]} -eq 0 ]] && return 0
    local o; for o in "${only[@]}"; do [[ $1 == *"$o"* ]] && return 0; done
    return 1
}

# Each job: "kind name command..." written to a list, run in a pool, summarised in order.
jobfile=$logs/.jobs; : > "$jobfile"
if [[ -d $build/tests ]]; then
    while read -r bin; do
        name=${bin#"$build/tests/"}
        selected "$name" || continue
        if [[ $cross == 1 ]]; then
            # A test whose source says "svla-test: cross-first-cpu" in its first lines (a long
            # integration run whose per-CPU kernels other tests cover) runs on the first CPU only.
            cpus=$qemu_cpus
            if head -12 "tests/$name.cpp" 2>/dev/null | grep -q 'svla-test: cross-first-cpu'; then cpus=${qemu_cpus%% *}; fi
            for cpu in $cpus; do
                echo "gtest $name@$cpu qemu-$arch-static -cpu $cpu $bin" >> "$jobfile"
            done
        else
            echo "gtest $name $bin" >> "$jobfile"
        fi
    done < <(find "$build/tests" -type f -name '*_test' -perm -u+x | sort)
fi
while [[ $scripts == 1 ]] && read -r script; do
    name=${script#tests/}
    selected "$name" || continue
    if [[ $cross == 1 ]] && ! head -5 "$script" | grep -q 'svla-test: cross'; then continue; fi
    echo "script $name bash $script" >> "$jobfile"
done < <(find tests -name '*_test.sh' | sort)

run_job() {  # kind name cmd...
    local kind=$1 name=$2; shift 2
    local log=$logs/${name//\//_}.log
    local start=$SECONDS
    # Each job has its own temporary folder (gtest's TempDir() reads TEST_TMPDIR), so the same test
    # run twice at once — two qemu CPU models, or a host and a cross build — never shares a file.
    local tmp=$logs/tmp/${name//\//_}
    mkdir -p "$tmp"
    export TEST_TMPDIR=$tmp/ TMPDIR=$tmp
    if [[ $kind == gtest ]]; then
        if [[ $cross == 1 ]]; then
            # The test binary and any tool it starts run under qemu-user with the cross libc and the
            # sysroot's libraries; $2 of the command line is the CPU model.
            export QEMU_LD_PREFIX=/usr/$arch-linux-gnu
            export LD_LIBRARY_PATH=$root/build/sysroot-$arch/usr/lib/$arch-linux-gnu
            export SVLA_TOOL_PREFIX="qemu-$arch-static -cpu ${name##*@}"
            export FASTRTPS_DEFAULT_PROFILES_FILE=$root/tests/support/fastdds-udp-only.xml
        fi
        SVLA_BUILD=$build SVLA_ROOT=$root "$@" --gtest_color=no > "$log" 2>&1
    else
        SVLA_BUILD=$build SVLA_ROOT=$root "$@" > "$log" 2>&1
    fi
    local rc=$?
    echo "$rc $((SECONDS - start))" > "$log.rc"
}
export -f run_job
export logs build arch cross root

# A simple pool: at most $jobs at once, longest-known jobs are not special-cased.
while read -r line; do
    while [[ $(jobs -rp | wc -l) -ge $jobs ]]; do wait -n; done
    # shellcheck disable=SC2086
    run_job $line < /dev/null &
done < "$jobfile"
wait

passed=0 failed=0 skipped=0
while read -r kind name _; do
    log=$logs/${name//\//_}.log
    read -r rc secs < "$log.rc"
    p=0 f=0 s=0
    if [[ $kind == gtest ]]; then
        p=$(sed -n 's/^\[  PASSED  \] \([0-9]*\) tests\{0,1\}\..*/\1/p' "$log" | tail -1)
        f=$(sed -n 's/^\[  FAILED  \] \([0-9]*\) tests\{0,1\}, listed below:.*/\1/p' "$log" | tail -1)
        s=$(sed -n 's/^\[  SKIPPED \] \([0-9]*\) tests\{0,1\}, listed below:.*/\1/p' "$log" | tail -1)
        p=${p:-0} f=${f:-0} s=${s:-0}
        if [[ $rc -ne 0 && $f -eq 0 ]]; then f=1; fi   # crashed or died before its summary
    else
        summary=$(grep -E '^[0-9]+ passed, [0-9]+ failed(, [0-9]+ skipped)?$' "$log" | tail -1)
        if [[ -n $summary ]]; then
            p=$(sed 's/ passed.*//' <<< "$summary")
            f=$(sed 's/.* passed, \([0-9]*\) failed.*/\1/' <<< "$summary")
            s=$(sed -n 's/.*failed, \([0-9]*\) skipped/\1/p' <<< "$summary"); s=${s:-0}
            if [[ $rc -ne 0 && $rc -ne 77 && $f -eq 0 ]]; then f=1; fi
        elif [[ $rc -eq 0 ]]; then p=1
        elif [[ $rc -eq 77 ]]; then s=1
        else f=1
        fi
    fi
    passed=$((passed + p)); failed=$((failed + f)); skipped=$((skipped + s))
    status=PASS; [[ $f -gt 0 ]] && status=FAIL; [[ $f -eq 0 && $p -eq 0 && $s -gt 0 ]] && status=SKIP
    printf '%-5s %-52s %4d passed %3d failed %3d skipped %5ss\n' "$status" "$name" "$p" "$f" "$s" "$secs"
    if [[ $status == FAIL ]]; then
        echo "----- last lines of $log -----"
        tail -40 "$log"
        echo "-----"
    fi
done < "$jobfile"

echo "$passed passed, $failed failed, $skipped skipped"
[[ $failed -eq 0 ]]
