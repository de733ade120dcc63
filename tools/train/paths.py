"""Where tools/train finds its inputs, with no heavy imports (structvla_reference.py, and through it the
test peers, import layout.py, which needs these and must not pull in torch). The training data are the
bundled BridgeData episodes and FAST tokenizer in tests/data/ (one copy, with their READMEs); npm's
tokenizers.js and tiktoken run from tests/peers/ (their one install, tools/deps/install.sh)."""
import os

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
DATA = os.path.join(ROOT, "tests", "data")
BRIDGE = os.path.join(DATA, "bridge_v1_octo_debug")
FRAMES = os.path.join(BRIDGE, "frames")
FAST_DIR = os.path.join(DATA, "fast_tokenizers", "fast_bridge_t5_s50")
PEERS = os.path.join(ROOT, "tests", "peers")
