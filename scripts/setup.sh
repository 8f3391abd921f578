#!/usr/bin/env bash
# Idempotent set-up: a virtual environment at .venv with the CPU torch wheel pinned first
# (an unpinned torch would pull a multi-GB CUDA build), then this project in editable mode with its
# dev (tests, baselines, Ray, rliable) and docs (mkdocs-material) extras.
# A second run only checks a stamp and returns.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
TORCH_PIN=${COE_MJ_TORCH:-torch==2.13.0}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
stamp=.venv/.coe-mj-setup
want="$(sha256sum pyproject.toml | cut -d' ' -f1) $TORCH_PIN"
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ] && .venv/bin/python -c "import coe_mj" 2>/dev/null; then
  exit 0
fi
.venv/bin/python -m pip install -q --disable-pip-version-check --upgrade pip
.venv/bin/python -m pip install -q --disable-pip-version-check "$TORCH_PIN"
.venv/bin/python -m pip install -q --disable-pip-version-check -e ".[dev,docs]"
printf '%s' "$want" > "$stamp"
