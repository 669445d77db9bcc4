#!/usr/bin/env bash
# Lint and type checks with the venv's pinned tools (pyproject.toml, optional group "lint"):
# ruff, mypy (config in pyproject.toml) and stubtest of the hand-written _solver.pyi against the
# built extension. Fails on any finding. Run from anywhere: ./tools/lint.sh
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}
rc=0
"$VENV/bin/ruff" check python tests tools codegen || rc=1
"$VENV/bin/mypy" || rc=1
"$VENV/bin/python" -m mypy.stubtest autoberth._solver || rc=1
exit "$rc"
