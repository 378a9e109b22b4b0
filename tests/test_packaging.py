"""The wheel a new user would build: shipped data, the console script and the declared dependencies.

Builds from a copy of the package sources (as a clean clone has them) with the environment's
setuptools, without installing anything and without an index.
"""

import ast
import json
import os
import re
import shutil
import subprocess
import sys
import zipfile
from importlib.metadata import packages_distributions
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.version import Version

import semcov

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("semcov", "dynamics")
# import name -> distribution where it differs, for modules not installed here (the rest are
# looked up in the installed distributions' metadata)
DISTRIBUTION = {"cv2": "opencv-python-headless", "yaml": "PyYAML", "pydrake": "drake", "zenoh": "eclipse-zenoh"}
# imported only by optional tools, declared as extras
EXTRA_IMPORTS = {"atheris": "fuzz", "ultralytics": "yolo", "ortools": "bench"}
# ROS 2 client packages come with a ROS 2 installation, not from a package index: only the bridge's
# `--via rclpy` imports them, after checking they are there (it exits 2 naming them when not).
ROS2_IMPORTS = {"rclpy", "nav_msgs", "map_msgs"}


def _pins() -> dict[str, str]:
    """requirements.txt: canonical name -> pinned version."""
    pins = {}
    for line in (ROOT / "requirements.txt").read_text().splitlines():
        line = line.split("#")[0].strip()
        if line:
            req = Requirement(line)
            (spec,) = req.specifier
            pins[_canon(req.name)] = spec.version
    return pins


def _canon(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _third_party_imports() -> set[str]:
    """Top-level modules imported anywhere in the packages' sources that are neither stdlib nor ours."""
    roots: set[str] = set()
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.Import):
                    roots.update(a.name.split(".")[0] for a in node.names)
                elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                    roots.add(node.module.split(".")[0])
    return {r for r in roots if r not in sys.stdlib_module_names and r not in PACKAGES and r != "__future__"} - ROS2_IMPORTS


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> zipfile.ZipFile:
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, src / name)
    for package in PACKAGES:
        shutil.copytree(ROOT / package, src / package, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    res = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--no-index", "-q",
                          "-w", str(tmp / "dist"), str(src)], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout + res.stderr
    (path,) = (tmp / "dist").glob("semcov-*.whl")
    return zipfile.ZipFile(path)


def _dist_info(wheel: zipfile.ZipFile, name: str) -> str:
    (path,) = [n for n in wheel.namelist() if re.fullmatch(rf"semcov-[^/]+\.dist-info/{name}", n)]
    return wheel.read(path).decode()


def test_wheel_ships_weights_and_model_files(wheel):
    names = set(wheel.namelist())
    shipped = [ROOT / "semcov/perception/weights" / f for f in ("unet_semcov.pt", "unet_semcov.json")]
    shipped += sorted(p for p in (ROOT / "dynamics/models").iterdir() if p.is_file())
    for path in shipped:
        arcname = path.relative_to(ROOT).as_posix()
        assert arcname in names, f"{arcname} missing from the wheel"
        assert wheel.read(arcname) == path.read_bytes()
    for path in _package_files():  # every module and data file of the packages
        assert path in names, f"{path} missing from the wheel"
    assert not any(n.startswith(("tests/", "worlds/", "notebooks/")) for n in names)


def _package_files() -> list[str]:
    """The packages' files as git tracks them (on disk, less caches, without a git checkout)."""
    res = subprocess.run(["git", "ls-files", "--", *PACKAGES], cwd=ROOT, capture_output=True, text=True)
    if res.returncode == 0 and res.stdout.strip():
        return [f for f in res.stdout.splitlines() if (ROOT / f).is_file()]
    return [p.relative_to(ROOT).as_posix() for package in PACKAGES for p in (ROOT / package).rglob("*")
            if p.is_file() and "__pycache__" not in p.parts and p.suffix != ".pyc"]


def test_wheel_version_and_console_script(wheel):
    metadata = _dist_info(wheel, "METADATA")
    assert re.search(r"^Version: (.+)$", metadata, re.M).group(1) == semcov.__version__
    assert Version(semcov.__version__) >= Version("0.2.0")
    entry_points = _dist_info(wheel, "entry_points.txt")
    assert re.search(r"^\[console_scripts\]\nsemcov = semcov\.__main__:main$", entry_points, re.M), entry_points


def test_wheel_declares_dependencies_the_lock_satisfies(wheel):
    metadata = _dist_info(wheel, "METADATA")
    requires = [Requirement(line.split(":", 1)[1].strip()) for line in metadata.splitlines() if line.startswith("Requires-Dist:")]
    runtime = {_canon(r.name): r for r in requires if r.marker is None}
    extras = {}
    for r in requires:
        if r.marker is not None:
            extra = re.search(r'extra == "([^"]+)"', str(r.marker)).group(1)
            extras.setdefault(extra, set()).add(_canon(r.name))
    assert {"test", "notebooks", "yolo"} <= set(extras)
    # every third-party module the code imports is declared, at run time or in its extra
    installed = packages_distributions()
    for module in sorted(_third_party_imports()):
        dists = {_canon(d) for d in installed.get(module, [DISTRIBUTION.get(module, module)])}
        declared = extras[EXTRA_IMPORTS[module]] if module in EXTRA_IMPORTS else set(runtime)
        where = f"extra {EXTRA_IMPORTS[module]}" if module in EXTRA_IMPORTS else "the runtime dependencies"
        assert dists & declared, f"{module} is imported but none of {sorted(dists)} is in {where}"
    # the pinned lock satisfies every declared range; torch stays on the pinned release
    pins = _pins()
    for name, req in runtime.items():
        assert name in pins, f"{name} is declared but not pinned in requirements.txt"
        assert req.specifier.contains(pins[name], prereleases=True), f"{req} does not admit the pin {pins[name]}"
    assert str(runtime["torch"].specifier) == "==2.13.0"
    for name in extras["test"] | extras["notebooks"]:
        assert name == "semcov" or name in pins


@pytest.mark.slow
def test_the_installed_wheel_plans_grounds_and_segments_without_the_checkout(wheel, tmp_path):
    """Installed from the wheel alone (no source tree on the path), `semcov run` plans and grounds
    the default world and segments the aerial world with the weights the wheel ships."""
    site = tmp_path / "site"
    res = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-index", "-q", "--target", str(site),
                          wheel.filename], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout + res.stderr
    worlds = tmp_path / "worlds"
    shutil.copytree(ROOT / "worlds", worlds)
    env = {**os.environ, "PYTHONPATH": str(site), "SEMCOV_GROUNDING_CACHE": "off", "SEMCOV_SEGMENTATION_CACHE": "off",
           "MPLBACKEND": "Agg"}
    run = [sys.executable, "-c", "import sys, semcov.__main__; sys.exit(semcov.__main__.main(sys.argv[1:]))"]
    where = subprocess.run([sys.executable, "-c", "import semcov, dynamics; print(semcov.__file__); print(dynamics.__file__)"],
                           cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60)
    assert all(line.startswith(str(site)) for line in where.stdout.split()), where.stdout + where.stderr
    default = subprocess.run([*run, "run", str(worlds / "default.yaml"), "--out", str(tmp_path / "d"), "--no-figures"],
                             cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
    assert default.returncode == 0, default.stdout + default.stderr
    assert "dynamics:" in default.stdout and "not grounded" not in default.stdout
    aerial = subprocess.run([*run, "run", str(worlds / "aerial_block.yaml"), "--out", str(tmp_path / "a"), "--no-figures",
                             "--no-dynamics"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
    assert aerial.returncode == 0, aerial.stdout + aerial.stderr
    assert "segmentation: unet" in aerial.stdout
    doc = json.loads((tmp_path / "a" / "plan.json").read_text())
    assert doc["perception"]["segmenter"] == "unet" and doc["perception"]["segmentation_cached"] is False
