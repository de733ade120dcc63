#!/usr/bin/env bash
# svla-policy against the Python implementation of StructVLA's step functions (structvla_reference.py),
# through --force-tokens: ≥ 300 steps per profile, malformed generations of every kind among them.
# Details in tests/peers/svla_policy_reference_peer.py.
set -u
root=$(cd "$(dirname "$0")/../.." && pwd)
exec /usr/bin/python3 "$root/tests/peers/svla_policy_reference_peer.py" "${SVLA_BUILD:?}/bin" 300
