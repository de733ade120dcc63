#!/usr/bin/env bash
# svla-test: cross
# The bundled test data is exactly what its READMEs describe.
cd "$(dirname "$0")" && sha256sum --quiet -c SHA256SUMS
