"""The package installs the usual ways: a colcon workspace build gives the ament_python layout that
``ros2 run`` expects, and ``pip install .`` alone (no requirements file) gives a package whose every module
imports."""

from __future__ import annotations

import configparser
import os
import re
import shutil
import subprocess
import sys
import venv
from pathlib import Path

import pytest

from support import ROOT

pytestmark = pytest.mark.slow

#: what a build needs of the checkout (no virtual environment, caches, bags or build outputs)
IGNORED = shutil.ignore_patterns(".git", ".venv", "__pycache__", "*.egg-info", ".mypy_cache", ".ruff_cache",
                                 ".pytest_cache", "build", "install", "log", "runs", "out", ".ros_log")


def console_scripts() -> list[str]:
    """The console script names declared in setup.py."""
    text = (ROOT / "setup.py").read_text()
    return re.findall(r'"([a-z-]+) = [a-z_.]+:[a-z_]+"', text)


def _clean_env() -> dict[str, str]:
    """The environment for a child from another ROS venv (see the developers' guide)."""
    return {k: v for k, v in os.environ.items() if k not in ("_ROS_WHEELS_BOOTSTRAP_COMPLETE", "LD_LIBRARY_PATH")}


def test_a_colcon_build_gives_the_ros2_run_layout(tmp_path: Path) -> None:
    pytest.importorskip("colcon_core", reason="colcon is not installed (requirements.txt pins colcon-core)")
    source = tmp_path / "ws" / "src" / "slip_biped"
    shutil.copytree(ROOT, source, ignore=IGNORED)
    workspace = tmp_path / "ws"
    proc = subprocess.run([sys.executable, "-m", "colcon", "build", "--packages-select", "slip_biped"],
                          capture_output=True, text=True, cwd=workspace, timeout=300, env=_clean_env())
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    prefix = workspace / "install" / "slip_biped"
    scripts = console_scripts()
    assert len(scripts) >= 15 and "slip-stability-monitor" in scripts
    for name in scripts:  # where `ros2 run slip_biped NAME` looks
        assert (prefix / "lib" / "slip_biped" / name).is_file(), name
    assert not (prefix / "bin").exists()
    share = prefix / "share" / "slip_biped"
    assert (share / "package.xml").is_file()
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / "slip_biped").is_file()
    for pattern in ("config/*.yaml", "config/ros/*.yaml", "config/ros/*.xml"):
        shipped = sorted(p.name for p in ROOT.glob(pattern))
        assert shipped and sorted(p.name for p in share.glob(pattern)) == shipped, pattern
    site = next((prefix / "lib").glob("python3*/site-packages"))
    env = {**_clean_env(), "PYTHONPATH": str(site)}
    helped = subprocess.run([str(prefix / "lib" / "slip_biped" / "slip-bag"), "--help"], capture_output=True,
                            text=True, cwd=tmp_path, timeout=120, env=env)
    assert helped.returncode == 0 and "usage: slip-bag" in helped.stdout, helped.stderr
    imported = subprocess.run([sys.executable, "-c", "import slip_sim; print(slip_sim.__file__)"],
                              capture_output=True, text=True, cwd=tmp_path, timeout=120, env=env)
    assert imported.stdout.strip().startswith(str(site)), imported.stdout + imported.stderr  # the installed copy
    # package:// configurations resolve in the install (found through AMENT_PREFIX_PATH, as `source
    # install/setup.bash` sets it)
    lookup = ("from slip_sim.config import config_dir, load_config\n"
              "print(config_dir(), load_config('package://slip_biped/config/trunk_slip_case_d.yaml').model)")
    found = subprocess.run([sys.executable, "-c", lookup], capture_output=True, text=True, cwd=tmp_path,
                           timeout=120, env={**env, "AMENT_PREFIX_PATH": str(prefix)})
    assert found.stdout.split() == [str(share / "config"), "trunk-slip"], found.stdout + found.stderr


def test_setup_cfg_has_the_ament_python_script_dirs() -> None:
    config = configparser.ConfigParser()
    config.read(ROOT / "setup.cfg")
    assert config["develop"]["script_dir"] == "$base/lib/slip_biped"
    assert config["install"]["install_scripts"] == "$base/lib/slip_biped"


def test_pip_install_alone_gives_a_package_that_imports(tmp_path: Path) -> None:
    """A fresh virtual environment, ``pip install .`` of a copy of the checkout without requirements.txt
    (the dependencies from setup.py's install_requires), then every module of the three packages imports
    and an entry point runs."""
    source = tmp_path / "slip_biped"
    shutil.copytree(ROOT, source, ignore=IGNORED)
    (source / "requirements.txt").unlink()
    env_dir = tmp_path / "venv"
    venv.create(env_dir, with_pip=True)
    python = env_dir / "bin" / "python"
    env = _clean_env()
    # --no-compile: byte-compiling every installed module is work this test does not need (what it imports
    # compiles as it imports)
    installed = subprocess.run([str(python), "-m", "pip", "install", "--disable-pip-version-check", "--no-compile",
                                "-q", str(source)], capture_output=True, text=True, cwd=tmp_path, timeout=900, env=env)
    assert installed.returncode == 0, installed.stdout[-2000:] + installed.stderr[-2000:]
    script = (
        "import importlib, pkgutil\n"
        "import slip_control, slip_msgs_py, slip_sim\n"
        "names = [m.name for p in (slip_sim, slip_control, slip_msgs_py)\n"
        "         for m in pkgutil.walk_packages(p.__path__, p.__name__ + '.')]\n"
        "for name in names:\n"
        "    importlib.import_module(name)\n"
        "print(len(names), slip_sim.__file__)\n"
    )
    imported = subprocess.run([str(python), "-c", script], capture_output=True, text=True, cwd=tmp_path,
                              timeout=300, env=env)
    assert imported.returncode == 0, imported.stderr[-3000:]
    count, location = imported.stdout.split()
    assert int(count) >= 90 and location.startswith(str(env_dir))  # the installed copy, not the checkout
    helped = subprocess.run([str(env_dir / "bin" / "slip-bringup"), "--help"], capture_output=True, text=True,
                            cwd=tmp_path, timeout=120, env=env)
    assert helped.returncode == 0 and "usage: slip-bringup" in helped.stdout, helped.stderr
