"""The wheel works outside the checkout.

``maturin build --release`` (the venv's maturin, the RUSTFLAGS of ./build.sh, so cargo reuses the
release build and nothing is compiled again) writes the wheel into this session's temporary
folder; a new venv there (no pip of its own: the test venv's pip installs into it) gets the wheel
and its pinned dependencies (from PyPI through pip's cache, ~20 s once cached). From a folder
outside the checkout, holding only a copy of scenarios/small.toml, that venv's ``autoberth``
docks it on the kinematic and on the dynamic plant. Nothing of the checkout is on its sys.path,
and nothing is written into the source tree (cargo's target folder aside).
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "python" / "autoberth"
DATA_FILES = ("autoberth/plants/vessels/cranchi-e41.toml", "autoberth/bus/dbc/autoberth.dbc")
EXTENSION = "autoberth/_solver.abi3.so"


def _run(cmd, **kw):
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)


def _tail(r) -> str:
    return f"exit {r.returncode}\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    maturin = Path(sys.executable).with_name("maturin")
    if not maturin.exists():
        pytest.fail(f"no maturin beside {sys.executable}: run ./build.sh (it installs the pinned one)")
    if not (ROOT / "build" / "solver" / "layout.rs").exists():
        pytest.fail("the generated solver (build/solver) is missing: run ./build.sh first")
    out = tmp_path_factory.mktemp("wheel")
    cmd = [maturin, "build", "--release", "--interpreter", sys.executable, "--out", out]
    if (ROOT / "rust" / "autoberth-solver" / "Cargo.lock").exists():
        cmd.append("--locked")
    # as ./build.sh: -C target-cpu=native unless RUSTFLAGS is set (even empty)
    env = dict(os.environ, RUSTFLAGS=os.environ.get("RUSTFLAGS", "-C target-cpu=native"))
    r = _run(cmd, cwd=ROOT, env=env, timeout=3600)
    wheels = sorted(out.glob("autoberth-*.whl"))
    assert r.returncode == 0 and len(wheels) == 1, f"maturin build failed: {_tail(r)}"
    return wheels[0]


@pytest.fixture(scope="module")
def venv(wheel, tmp_path_factory) -> Path:
    """A new venv outside the checkout with the wheel and its pinned dependencies installed."""
    where = tmp_path_factory.mktemp("venv") / "venv"
    r = _run([sys.executable, "-m", "venv", "--without-pip", where], timeout=600)
    assert r.returncode == 0, f"python -m venv failed: {_tail(r)}"
    py = where / "bin" / "python"
    r = _run([sys.executable, "-m", "pip", "--python", py, "install", "--no-compile",
              "--disable-pip-version-check", "--quiet", wheel], timeout=1800,
             env=_clean_env(os.environ))
    assert r.returncode == 0, f"installing the wheel failed: {_tail(r)}"
    return where


def _clean_env(base, venv: Path | None = None) -> dict:
    """The environment without anything that would lead back to the checkout."""
    env = {k: v for k, v in base.items()
           if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV", "PYTHONSTARTUP")
           and not (k.startswith("AUTOBERTH_") and k != "AUTOBERTH_JIT_DIR")}
    if venv is not None:
        env["VIRTUAL_ENV"] = str(venv)
        env["PATH"] = f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    return env


@pytest.fixture(scope="module")
def workdir(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("outside")
    shutil.copyfile(ROOT / "scenarios" / "small.toml", d / "small.toml")
    return d


def _inside(path, root=ROOT) -> bool:
    return Path(path).resolve().is_relative_to(root)


def test_the_wheel_holds_the_extension_and_the_package_data(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    for name in (EXTENSION, *DATA_FILES):
        assert name in names, f"{name} is not in {wheel.name}"
    # every file of the package (sources, stubs, data) is shipped
    shipped = {f"autoberth/{f.relative_to(PACKAGE).as_posix()}" for f in PACKAGE.rglob("*")
               if f.is_file() and "__pycache__" not in f.parts and f.suffix not in (".pyc", ".so")}
    assert not shipped - names, f"missing from the wheel: {sorted(shipped - names)}"


def test_the_installed_package_is_the_wheels(venv, workdir):
    probe = ("import json, sys, autoberth, autoberth._solver as s\n"
             "from autoberth.bus import codec\n"
             "from autoberth.plants.vessel_model import DEFAULT_VESSEL, load_vessel\n"
             "codec.Codec(); load_vessel()\n"
             "print(json.dumps({'file': autoberth.__file__, 'solver': s.__file__, 'path': sys.path,"
             " 'profile': s.build_profile(), 'dbc': str(codec.DBC_PATH),"
             " 'vessel': str(DEFAULT_VESSEL)}))")
    r = _run([venv / "bin" / "python", "-c", probe], cwd=workdir, env=_clean_env(os.environ, venv),
             timeout=300)
    assert r.returncode == 0, _tail(r)
    got = json.loads(r.stdout.strip().splitlines()[-1])
    for key in ("file", "solver", "dbc", "vessel"):
        assert not _inside(got[key]), f"{key} {got[key]} is in the checkout"
        assert _inside(got[key], venv), f"{key} {got[key]} is not in the new venv"
    assert not [p for p in got["path"] if p and _inside(p)], got["path"]
    assert got["profile"] == "release"


@pytest.mark.parametrize("plant", [None, "dynamic"], ids=["kinematic", "dynamic"])
def test_the_installed_cli_docks_outside_the_checkout(venv, workdir, plant):
    out = f"out-{plant or 'kinematic'}"
    args = ["dock", "small.toml", "--out", out] + (["--plant", plant] if plant else [])
    r = _run([venv / "bin" / "autoberth", *args], cwd=workdir, env=_clean_env(os.environ, venv),
             timeout=1200)
    assert r.returncode == 0, _tail(r)
    m = json.loads((workdir / out / "metrics.json").read_text())
    assert m["docked"] is True and m["collision"] is False, m
    assert m["plant"] == (plant or "kinematic")


def test_the_scaling_study_outside_a_checkout_is_one_line(venv, workdir):
    """It builds solvers from codegen/ and rust/: without a checkout, one line and exit 2."""
    r = _run([venv / "bin" / "autoberth", "bench", "small.toml", "--horizon", "20", "40",
              "--out", "bench-out"], cwd=workdir, env=_clean_env(os.environ, venv), timeout=300)
    assert r.returncode == 2, _tail(r)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "needs a source checkout" in lines[0] and "--source" in lines[0], r.stderr
    assert not (workdir / "build").exists()
