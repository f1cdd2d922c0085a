#!/usr/bin/env bash
# The test command of the README and of CI: install (idempotent), then the whole suite.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install.sh
exec .venv/bin/python -m pytest -q --durations=12 "$@"
