#!/usr/bin/env bash
# svla-convert of a miniature StructVLA checkpoint with the settings it was trained for (docs/mini-model.md):
# the Bridge profile, the shipped VQ tokenizer and norm stats, 80x80 views. The one place those settings
# are written; `make mini-model`, tools/demo/run-demo.sh and the mini-model tests call it.
#
#   tools/train/convert-mini.sh SVLA_CONVERT HF_DIR [svla-convert options: --quant Q, --vq-decoder, -o OUT.svm ...]
set -euo pipefail
ship=$(cd "$(dirname "$0")" && pwd)/mini-bridge
convert=$1 hf=$2
shift 2
exec "$convert" --hf "$hf" --policy bridge --vq "$ship/vq" --norm-stats "$ship/norm_stats.json" --view-size 80x80 "$@"
