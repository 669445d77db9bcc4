#!/usr/bin/env bash
# Lint and type checks with the venv's pinned tools (pyproject.toml, optional group "lint"):
# ruff, mypy (config in pyproject.toml) and stubtest of the hand-written _solver.pyi against the
# built extension installed in the venv. Fails on any finding. Run from anywhere: ./tools/lint.sh
# No caches in the checkout: ruff runs without one (it is fast), mypy's lives in the user's cache
# folder (one per checkout: two checkouts checked at once raced on a shared one, and mypy stopped
# with an internal error), and stubtest (which writes one where it runs) runs in a temporary folder.
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
cd "$ROOT"
VENV=$(cd "${VENV:-.venv}" && pwd)
checkout=$(printf '%s' "$ROOT" | sha256sum | cut -c1-12)
export MYPY_CACHE_DIR=${MYPY_CACHE_DIR:-${XDG_CACHE_HOME:-$HOME/.cache}/autoberth/mypy-$checkout}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
rc=0
"$VENV/bin/ruff" check --no-cache python tests tools codegen || rc=1
"$VENV/bin/mypy" || rc=1
(cd "$tmp" && "$VENV/bin/python" -m mypy.stubtest autoberth._solver) || rc=1
exit "$rc"
