#!/usr/bin/env bash
# The real-franka camera path (crop, resize, Emu3's smart_resize resize) against Pillow: identical pixels.
set -u
root=$(cd "$(dirname "$0")/../.." && pwd)
exec /usr/bin/python3 "$root/tests/peers/vision_two_stage_peer.py"
