"""The release files: ``python -m build`` makes an sdist and a wheel that ``twine check`` accepts,
both carry the version of ``fracctl.__version__`` (its one source), and the wheel installed into
a fresh virtual environment runs ``fracctl`` from outside the source tree.

No network: the build uses this environment's setuptools (``--no-isolation``), the wheel is
installed with ``--no-deps --no-index``, and a ``.pth`` file appends this environment's
site-packages to the new environment's path for the dependencies (numpy, casadi, ...), after the
new environment's own site-packages, so ``import fracctl`` finds the installed wheel.
"""

from __future__ import annotations

import ast
import json
import os
import site
import subprocess
import sys
import tarfile
import venv
import zipfile
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]


def _source_version() -> str:
    tree = ast.parse((ROOT / "fracctl" / "__init__.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(
            isinstance(t, ast.Name) and t.id == "__version__" for t in node.targets
        ):
            return ast.literal_eval(node.value)
    raise AssertionError("fracctl/__init__.py has no __version__ = '...'")


def _run(cmd, **kw) -> subprocess.CompletedProcess:
    proc = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)
    assert proc.returncode == 0, f"{cmd} exited {proc.returncode}:\n{proc.stdout}\n{proc.stderr}"
    return proc


@pytest.fixture(scope="module")
def dist(tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("dist")
    _run([sys.executable, "-m", "build", "--no-isolation", "--outdir", out, ROOT], cwd=ROOT)
    files = {p.suffix: p for p in out.iterdir()}
    assert sorted(files) == [".gz", ".whl"], sorted(p.name for p in out.iterdir())
    return {"wheel": files[".whl"], "sdist": files[".gz"]}


def test_wheel_and_sdist_carry_the_one_version(dist):
    version = _source_version()
    assert dist["wheel"].name == f"fracctl-{version}-py3-none-any.whl"
    assert dist["sdist"].name == f"fracctl-{version}.tar.gz"
    with zipfile.ZipFile(dist["wheel"]) as whl:
        names = whl.namelist()
        meta = whl.read(f"fracctl-{version}.dist-info/METADATA").decode()
        entry_points = whl.read(f"fracctl-{version}.dist-info/entry_points.txt").decode()
    assert f"\nVersion: {version}\n" in meta
    assert "fracctl = fracctl.cli:main" in entry_points
    assert "fracctl/cli.py" in names or "fracctl/cli/__init__.py" in names
    # the package data: the bundled URDF arms (built-in scenarios are Python, not files) and
    # the py.typed marker (PEP 561: type checkers read fracctl's annotations)
    data = sorted(n for n in names if n.startswith("fracctl/") and not n.endswith(".py"))
    assert data == ["fracctl/data/two_link.urdf", "fracctl/data/ur5.urdf", "fracctl/py.typed"], data
    assert not [n for n in names if n.startswith(("tests/", "docs/", "notebooks/"))]
    with tarfile.open(dist["sdist"]) as sdist:
        members = sdist.getnames()
        pkg_info = sdist.extractfile(f"fracctl-{version}/PKG-INFO").read().decode()
    assert f"\nVersion: {version}\n" in pkg_info
    for path in ("README.md", "LICENSE", "pyproject.toml", "docs/conf.py", "docs/paper-notes.md",
                 "tests/test_wheel.py", "notebooks/01_stability.ipynb"):
        assert f"fracctl-{version}/{path}" in members, path
    assert not [m for m in members if "/docs/_build/" in m or "/docs/_generated/" in m]


def test_twine_check_accepts_both(dist):
    proc = _run([sys.executable, "-m", "twine", "check", "--strict", dist["wheel"], dist["sdist"]])
    assert proc.stdout.count("PASSED") == 2, proc.stdout


@pytest.fixture(scope="module")
def fresh_env(dist, tmp_path_factory) -> Path:
    home = tmp_path_factory.mktemp("venv")
    venv.EnvBuilder(with_pip=False, clear=True).create(home)
    python = home / ("Scripts" if os.name == "nt" else "bin") / "python"
    _run([sys.executable, "-m", "pip", "--python", python, "install", "--no-deps", "--no-index",
          "--quiet", dist["wheel"]], env=_clean_env())
    own = Path(_run([python, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                    env=_clean_env()).stdout.strip())
    deps = [p for p in site.getsitepackages() if Path(p).is_dir()]
    (own / "_fracctl_test_dependencies.pth").write_text("\n".join(deps) + "\n")
    return home


def _clean_env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env["MPLBACKEND"] = "Agg"
    return env


def test_installed_wheel_runs_outside_the_source_tree(fresh_env, tmp_path):
    bindir = fresh_env / ("Scripts" if os.name == "nt" else "bin")
    env = _clean_env()
    where = _run([bindir / "python", "-c", "import fracctl; print(fracctl.__file__)"],
                 cwd=tmp_path, env=env).stdout.strip()
    assert Path(where).is_relative_to(fresh_env), where
    assert not Path(where).is_relative_to(ROOT), where

    stab = _run([bindir / "fracctl", "stability", "70s^1.8+1400s+2000"], cwd=tmp_path, env=env)
    print(f"$ fracctl stability \"70s^1.8+1400s+2000\"\n{stab.stdout}")
    assert "w5,6      0.8842 ± 0.6303i         0.6193   0 principal" in stab.stdout  # eq (57)
    assert "verdict: stable" in stab.stdout

    sim = _run([bindir / "fracctl", "simulate", "paper-sim1", "--no-figures", "--no-progress"],
               cwd=tmp_path, env=env)
    print(f"$ fracctl simulate paper-sim1 --no-figures\n{sim.stdout}")
    result = json.loads((tmp_path / "fracctl-out" / "paper-sim1" / "result.json").read_text())
    metrics = result["metrics"]
    # the paper's Simulation 1 claims: about 7 cm in task space, below 7e-3 rad in joint space
    assert 0.065 < metrics["ts_error_max_ss_m"] < 0.075
    assert metrics["js_error_max_ss_rad"] < 7e-3
    assert not list(tmp_path.rglob("*.png"))
