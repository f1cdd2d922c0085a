#!/usr/bin/env bash
# Create .venv (if missing) and install GenBot with its pinned dependencies into it.
# torch==2.13.0 is pinned so pip takes the CPU wheel instead of downloading a CUDA build.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -x .venv/bin/python ]; then
    python3 -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e '.[dev]'
