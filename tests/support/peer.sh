# svla tests — sourced by a peer test script (tests/peers/*_test.sh and the like) whose peer may be
# missing on a developer's machine:   peer_missing "python3-torch is not installed (tools/deps/install.sh test)"
# Outside CI it skips (exit 77, which tests/run.sh counts as skipped); under CI=true a missing peer is
# a failure (exit 1), never a quiet skip: CI must check against the independent implementation.
peer_missing() {
    if [[ ${CI:-} == true ]]; then
        echo "FAIL (CI=true, a missing peer is a failure): $*"
        exit 1
    fi
    echo "skip: $*"
    exit 77
}
