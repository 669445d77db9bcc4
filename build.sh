#!/usr/bin/env bash
# autoberth set-up, run and test.
#   ./build.sh        set up (idempotent): .venv, pinned deps, code generation, release build
#   ./build.sh run    set up, then dock the default scenario into out/
#   ./build.sh test   set up, then run the test suite
set -euo pipefail
cd "$(dirname "$0")"
PY=${PYTHON:-python3}
VENV=.venv

log() { printf '\033[1m[build]\033[0m %s\n' "$*" >&2; }

setup() {
  local t0=$SECONDS
  if [ ! -x "$VENV/bin/python" ]; then
    log "creating $VENV"
    "$PY" -m venv "$VENV"
  fi
  # Pinned Python dependencies (pyproject.toml); pip is a no-op when they are present.
  local stamp="$VENV/.deps-stamp" want
  want=$(sha256sum pyproject.toml | cut -d' ' -f1)
  if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
    log "installing pinned Python dependencies"
    "$VENV/bin/python" -m pip install --quiet --upgrade "pip>=23" >/dev/null
    "$VENV/bin/python" -m pip install --quiet "maturin==1.16.0" \
      $("$VENV/bin/python" - <<'PYEOF'
import tomllib
d = tomllib.load(open("pyproject.toml", "rb"))["project"]
print(" ".join(d["dependencies"] + sum(d["optional-dependencies"].values(), [])))
PYEOF
)
    echo "$want" > "$stamp"
  fi
  # Code generation (skipped when the formulation and sizes are unchanged).
  PYTHONPATH=python "$VENV/bin/python" codegen/generate.py
  # Release build of the pyo3 extension into the venv (cargo rebuilds only what changed).
  log "building the Rust solver (release)"
  local cargo_flags=()
  [ -f rust/autoberth-solver/Cargo.lock ] && cargo_flags+=(--locked)
  # For this machine's CPU (the extension is built where it runs and never shipped): wider
  # vector instructions for the evaluator's loops, the same IEEE arithmetic (Rust never fuses a
  # multiply and an add by itself), so the iterates are bit for bit a generic build's. A
  # RUSTFLAGS of your own (even empty, for a portable build) replaces it.
  RUSTFLAGS=${RUSTFLAGS-"-C target-cpu=native"} VIRTUAL_ENV="$PWD/$VENV" PATH="$PWD/$VENV/bin:$PATH" \
    "$VENV/bin/maturin" develop --release --quiet "${cargo_flags[@]}" 2>&1 \
    | grep -vE "^(warning: icasadi|Requirement already satisfied|📦|🔗|🐍|💻|✏️|🛠|🍹|📡)" >&2 || true
  "$VENV/bin/python" -c "import autoberth._solver as s; assert s.build_profile() == 'release', s.build_profile()" \
    || { log "the solver extension did not build"; exit 1; }
  log "set-up done in $((SECONDS - t0)) s"
}

case "${1:-}" in
  "") setup ;;
  run)
    setup
    "$VENV/bin/autoberth" dock scenarios/krossholmen.toml --out out --animate
    ;;
  test)
    setup
    shift || true
    set +e
    "$VENV/bin/python" -m pytest "$@"
    rc=$?
    set -e
    if [ "$rc" -eq 5 ]; then log "pytest collected no tests: failing"; exit 1; fi
    exit "$rc"
    ;;
  *) echo "usage: ./build.sh [run|test [pytest args]]" >&2; exit 2 ;;
esac
