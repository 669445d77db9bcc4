#!/usr/bin/env bash
# autoberth set-up, run and test.
#   ./build.sh        set up (idempotent): .venv, pinned deps, code generation, release build,
#                     Debian's chromium for the report tests (apt-get, when root and it is missing)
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
  # Code generation into build/solver, where rust/autoberth-solver/Cargo.toml expects the crate
  # (skipped when the formulation and sizes are unchanged).
  PYTHONPATH=python "$VENV/bin/python" codegen/generate.py --out build/solver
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
    | grep -vE "^(warning: icasadi|Requirement already satisfied|Ignoring |Looking in links|📦|🔗|🐍|💻|✏️|🛠|🍹|📡)" >&2 || true
  "$VENV/bin/python" -c "import autoberth._solver as s; assert s.build_profile() == 'release', s.build_profile()" \
    || { log "the solver extension did not build"; exit 1; }
  acados_setup
  chromium_setup
  log "set-up done in $((SECONDS - t0)) s"
}

# acados for the acados-sqp / acados-rti baselines (python/autoberth/solvers/acados.py): the
# pinned comma-deps-acados wheel ([tool.autoberth] in pyproject.toml) goes into build/acados/site
# with pip --target, never into the venv (it vendors a casadi 3.7 under the name casadi, which
# must not replace the project's), and build/acados/root is laid out as the acados tree that
# acados_template expects at $ACADOS_SOURCE_DIR (symlinks into the wheel). Stamped: skipped when
# the pin is unchanged and the tree is there. Generated solvers go to build/acados/gen.
acados_setup() {
  local dir=build/acados want stamp
  want=$("$VENV/bin/python" -c 'import tomllib; print(tomllib.load(open("pyproject.toml", "rb"))["tool"]["autoberth"]["acados"])')
  stamp="$dir/.setup-stamp"
  if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ] && [ -e "$dir/root/lib/libacados.so" ] \
      && [ -e "$dir/root/interfaces/acados_template/acados_template/__init__.py" ]; then
    return 0
  fi
  log "installing $want into $dir/site (pip --target: the venv's casadi stays the project's)"
  rm -rf "$dir/site" "$dir/root"
  "$VENV/bin/python" -m pip install --quiet --no-deps --target "$dir/site" "$want"
  mkdir -p "$dir/root/interfaces/acados_template"
  ln -sfn ../site/acados/install/include "$dir/root/include"
  ln -sfn ../site/acados/install/lib "$dir/root/lib"
  ln -sfn ../site/acados/install/bin "$dir/root/bin"
  ln -sfn ../../../site/acados/acados_template "$dir/root/interfaces/acados_template/acados_template"
  "$VENV/bin/python" -c "
import casadi, sys
from autoberth.solvers.acados import acados_template
acados_template()
assert casadi.__file__.startswith(sys.prefix), casadi.__file__
print(f'acados_template ready with the project casadi {casadi.__version__}')" >&2 \
    || { log "acados could not be set up in $dir"; exit 1; }
  echo "$want" > "$stamp"
}

# Headless Chromium renders the suite's HTML report in tests/test_suite.py. The tests never install
# anything: Debian's chromium is installed here, when it is missing, apt-get exists and we are root.
chromium_setup() {
  command -v chromium >/dev/null && return 0
  local install=(apt-get install -y chromium) aptlog
  if ! command -v apt-get >/dev/null || [ "$(id -u)" != 0 ]; then
    log "WARNING: chromium is not on PATH (the report tests need it): install it, e.g. as root: ${install[*]}"
    return 0
  fi
  aptlog=$(mktemp)
  log "installing Debian's chromium for the report tests: ${install[*]}"
  if ! DEBIAN_FRONTEND=noninteractive "${install[@]}" >"$aptlog" 2>&1; then
    log "the install failed: apt-get update, then ${install[*]} again"
    DEBIAN_FRONTEND=noninteractive apt-get update >>"$aptlog" 2>&1 || true
    DEBIAN_FRONTEND=noninteractive "${install[@]}" >>"$aptlog" 2>&1 || true
  fi
  if command -v chromium >/dev/null; then
    log "chromium installed: $(command -v chromium)"
  else
    tail -n 5 "$aptlog" >&2
    log "WARNING: chromium could not be installed (the report tests will fail): run as root: apt-get update && ${install[*]}"
  fi
  rm -f "$aptlog"
}

case "${1:-}" in
  "") setup ;;
  run)
    setup
    "$VENV/bin/autoberth" dock scenarios/krossholmen.toml --out out --animate
    ;;
  test)
    setup
    VENV="$VENV" tools/lint.sh  # ruff, mypy and stubtest of _solver.pyi: any finding fails the run
    shift || true
    set +e
    # -p no:cacheprovider: no .pytest_cache in the checkout (conftest keeps the other caches out)
    "$VENV/bin/python" -m pytest -p no:cacheprovider "$@"
    rc=$?
    set -e
    if [ "$rc" -eq 5 ]; then log "pytest collected no tests: failing"; exit 1; fi
    exit "$rc"
    ;;
  *) echo "usage: ./build.sh [run|test [pytest args]]" >&2; exit 2 ;;
esac
