"""Scaling study: solve time against the horizon N and the number of static slots.

It needs a source checkout (``codegen/generate.py`` and ``rust/autoberth-solver``): ``--source
DIR`` names it, by default the current directory when it is one; an installed package alone cannot
build solvers. One solver is generated and compiled per size into ``BUILD/<tag>/`` (``--build
BUILD``, by default ``build/scaling`` of the checkout, its ignored build folder; nothing else is
written but the results in ``--out``), which mirrors the repository (``rust/autoberth-solver``
beside ``build/solver``), so the wrapper crate builds there unchanged (cached: codegen's
fingerprint skips unchanged sizes, cargo unchanged builds; cargo's target folder is
``BUILD/target``). Each size runs in its own process, with ``AUTOBERTH_SOLVER_EXTENSION`` naming
its build, because the generated C keeps its workspaces in global statics and two generated
solvers cannot share one binary.

    autoberth bench SCENARIO... --horizon 20 40 80 --static-slots 8 16 32 [--source DIR] [--build DIR]
"""
from __future__ import annotations

import importlib.util
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from ..ocp import Sizes
from ..solvers.panoc import EXTENSION_ENV

_WRAPPER_FILES = ("Cargo.toml", "Cargo.lock", "build.rs", "src/lib.rs", "src/native.rs")
GENERATOR = Path("codegen") / "generate.py"
WRAPPER = Path("rust") / "autoberth-solver"


def find_checkout(source: str | os.PathLike | None = None) -> Path:
    """The source checkout the study builds from: ``source``, or the current directory. Raises
    ValueError (one line) when it holds no ``codegen/generate.py`` and ``rust/autoberth-solver``."""
    root = Path.cwd() if source is None else Path(source)
    missing = [str(p) for p in (GENERATOR, WRAPPER / "Cargo.toml") if not (root / p).is_file()]
    if missing:
        where = "the current directory" if source is None else str(source)
        raise ValueError(f"the scaling study builds one solver per size and needs a source checkout, "
                         f"but {where} has no {' or '.join(missing)}: run it from the checkout "
                         f"or pass --source DIR")
    return root.resolve()


def _generator(root: Path):
    """The checkout's codegen/generate.py as a module (it finds the checkout from its own path)."""
    spec = importlib.util.spec_from_file_location("autoberth_codegen_generate", root / GENERATOR)
    if spec is None or spec.loader is None:
        raise RuntimeError(f"cannot load {root / GENERATOR}")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _build(sizes: Sizes, root: Path, base: Path, log) -> dict:
    """Generate and compile the extension for ``sizes`` from the checkout ``root`` into
    ``base``; return paths and timings."""
    gen = _generator(root)
    tree = base / sizes.tag()  # a mirror of the repository's layout for this size
    t0 = time.perf_counter()
    crate = gen.generate(sizes, tree / "build" / "solver")
    t_gen = time.perf_counter() - t0
    wrapper = tree / WRAPPER
    for name in _WRAPPER_FILES:
        src, dst = root / WRAPPER / name, wrapper / name
        if not dst.exists() or dst.read_bytes() != src.read_bytes():
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, dst)
    env = dict(os.environ, PYO3_PYTHON=sys.executable, CARGO_TARGET_DIR=str(base / "target"))
    log(f"compiling {sizes.tag()} ...")
    t0 = time.perf_counter()
    r = subprocess.run(["cargo", "build", "--release", "--offline", "--locked", "--features",
                        "pyo3/extension-module", "--manifest-path", str(wrapper / "Cargo.toml")],
                       env=env, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"building {sizes.tag()} failed:\n{r.stderr[-2000:]}")
    t_build = time.perf_counter() - t0
    so = tree / "_solver.abi3.so"
    shutil.copyfile(base / "target" / "release" / "lib_solver.so", so)
    info = json.loads((crate / "codegen.json").read_text())
    return {"so": str(so), "codegen_s": round(t_gen, 2), "compile_s": round(t_build, 2),
            "generated_c_bytes": info["generated_c_bytes"]}


def _worker(sizes: Sizes, scenarios: list[str]) -> dict:
    """Run inside a process whose AUTOBERTH_SOLVER_EXTENSION names the per-size build."""
    from ..api import simulate
    from ..control.mpc import MpcConfig
    from ..outputs.metrics import compute_metrics
    from ..scenario import load_scenario
    from ..solvers.panoc import PanocSolver

    ms, its, eval_us, grad_us, docked = [], [], [], [], []
    for path in scenarios:
        sc = load_scenario(path)
        solver = PanocSolver(sizes)
        rec: list = []
        run = simulate(sc, config=MpcConfig(sizes=sizes), solver=solver,
                       on_step=lambda k, e, res, rec=rec: rec.append((res.outcome.iterations, res.params,
                                                                      res.warm)))
        m = compute_metrics(run)
        docked.append(bool(m["docked"]))
        ms += list(run.solve_ms)
        its += [r[0] for r in rec]
        for _, p, warm in rec[:: max(len(rec) // 20, 1)]:
            c, g = solver.time_evaluations(warm, p, 200)
            eval_us.append(c)
            grad_us.append(g)
    return {"median_ms": float(np.median(ms)), "p95_ms": float(np.percentile(ms, 95)),
            "max_ms": float(np.max(ms)), "median_iterations": float(np.median(its)),
            "cost_us": float(np.median(eval_us)), "gradient_us": float(np.median(grad_us)),
            "docked": f"{sum(docked)}/{len(docked)}", "steps": len(ms)}


def _fit(x, y) -> float | None:
    x, y = np.asarray(x, float), np.asarray(y, float)
    if len(x) < 2 or np.any(y <= 0):
        return None
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def run_scaling(scenarios: list[str], horizons, slots, out: Path, log=print, *,
                source: str | os.PathLike | None = None,
                build: str | os.PathLike | None = None) -> dict:
    """Build, run and report every size. ``source``: the checkout (default: the current
    directory, see ``find_checkout``); ``build``: the folder the per-size builds go into (default
    ``build/scaling`` of the checkout)."""
    root = find_checkout(source)
    default = Sizes()
    grid = sorted({(n, default.n_static) for n in horizons} | {(default.horizon, s) for s in slots})
    base = (root / "build" / "scaling" if build is None else Path(build)).resolve()
    base.mkdir(parents=True, exist_ok=True)
    rows: list[dict] = []
    for n, s in grid:
        sizes = Sizes(horizon=n, n_static=s)
        b = _build(sizes, root, base, log)
        log(f"running {sizes.tag()} on {len(scenarios)} scenario(s) ...")
        proc = subprocess.run([sys.executable, "-m", "autoberth.bench.scaling", "--worker", str(n), str(s),
                               *scenarios], capture_output=True, text=True,
                              env=dict(os.environ, **{EXTENSION_ENV: b["so"]}))
        if proc.returncode != 0:
            raise RuntimeError(f"scaling run {sizes.tag()} failed:\n{proc.stderr[-2000:]}")
        res = json.loads(proc.stdout.strip().splitlines()[-1])
        rows.append({"horizon": n, "n_static": s, **b, **res})
    by_n = [r for r in rows if r["n_static"] == default.n_static]
    by_s = [r for r in rows if r["horizon"] == default.horizon]
    fits = {
        "median_ms_vs_N": _fit([r["horizon"] for r in by_n], [r["median_ms"] for r in by_n]),
        "gradient_us_vs_N": _fit([r["horizon"] for r in by_n], [r["gradient_us"] for r in by_n]),
        "median_ms_vs_slots": _fit([r["n_static"] for r in by_s], [r["median_ms"] for r in by_s]),
        "gradient_us_vs_slots": _fit([r["n_static"] for r in by_s], [r["gradient_us"] for r in by_s]),
    }
    doc = {"rows": rows, "fitted_exponents": fits, "scenarios": scenarios}
    out.mkdir(parents=True, exist_ok=True)
    (out / "scaling.json").write_text(json.dumps(doc, indent=1))
    lines = ["# Scaling: PANOC solve time against N and static slots", "",
             f"Scenarios: {', '.join(Path(s).stem for s in scenarios)}. Closed loops driven by PANOC at each size.",
             "", "| N | static slots | docked | median ms | p95 ms | max ms | median iterations | cost µs | "
             "gradient µs | generated C KiB | codegen s | compile s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['horizon']} | {r['n_static']} | {r['docked']} | {r['median_ms']:.3f} | "
                     f"{r['p95_ms']:.3f} | {r['max_ms']:.2f} | {r['median_iterations']:.0f} | "
                     f"{r['cost_us']:.1f} | {r['gradient_us']:.1f} | {r['generated_c_bytes'] / 1024:.0f} | "
                     f"{r['codegen_s']:.1f} | {r['compile_s']:.1f} |")
    lines += ["", "Fitted exponents (time ∝ size^k, least squares on logs): " + ", ".join(
        f"{k} = {'—' if v is None else f'{v:.2f}'}" for k, v in fits.items()), ""]
    (out / "scaling.md").write_text("\n".join(lines))
    print("\n".join(lines))
    return doc


if __name__ == "__main__":
    if len(sys.argv) > 3 and sys.argv[1] == "--worker":
        n, s = int(sys.argv[2]), int(sys.argv[3])
        print(json.dumps(_worker(Sizes(horizon=n, n_static=s), sys.argv[4:])))
    else:
        raise SystemExit("usage: autoberth bench SCENARIO... --horizon N... --static-slots S...")
