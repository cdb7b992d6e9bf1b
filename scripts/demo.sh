#!/usr/bin/env bash
# `make demo`: runs the most complete thing that exists and says what it did.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ -f tools/demo.py ]; then exec .venv/bin/python tools/demo.py "$@"; fi
echo "demo: the deploy demo (tools/demo.py) does not exist yet; showing the motion library instead."
.venv/bin/python tools/motions.py check motions/data
