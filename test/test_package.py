"""The repository is one ament_python package that colcon and the ament index see as such."""

import ast
import re
import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
EXECUTABLES = ("sim_node", "controller_node", "wave_node")


def test_colcon_lists_the_package_as_ament_python():
    colcon = shutil.which("colcon")
    assert colcon, "colcon is not on PATH"
    out = subprocess.run([colcon, "list"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    rows = [line.split() for line in out.splitlines()]
    assert ["gyropto_ros", ".", "(ros.ament_python)"] in rows, out


def test_setup_py_declares_each_node_executable():
    tree = ast.parse((ROOT / "setup.py").read_text())
    strings = [n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, str)]
    scripts = {s.split("=")[0].strip() for s in strings if "=" in s and ":" in s}
    assert set(EXECUTABLES) <= scripts, scripts


def test_executables_are_installed_where_ros2_run_looks():
    from gyropto_ros.io.processes import executable

    for name in EXECUTABLES:
        path = executable(name)
        assert path.parent.name == "gyropto_ros" and path.parent.parent.name == "lib"
        assert os.access(path, os.X_OK)


def test_installed_share_has_the_config_files():
    from ament_index_python.packages import get_package_share_directory

    share = Path(get_package_share_directory("gyropto_ros"))
    for f in sorted((ROOT / "config").glob("*.yaml")):
        assert (share / "config" / f.name).is_file(), f"{f.name} is not installed: rebuild (./run.sh setup)"
    assert (share / "launch" / "gyropto.launch.py").is_file()


@pytest.mark.parametrize("name", ["ruff.toml", "requirements.txt", ".ci/run", "run.sh"])
def test_tooling_file_present(name):
    assert (ROOT / name).is_file()


def test_ci_runs_the_test_command_and_the_readme_documents_only_commands_that_exist():
    ci = (ROOT / ".ci" / "run").read_text()
    commands = [line for line in ci.splitlines() if line.strip() and not line.lstrip().startswith("#")]
    assert commands[-1].strip() == "exec ./run.sh test", commands
    run_sh = (ROOT / "run.sh").read_text()
    verbs = set(re.findall(r"^  ([a-z]+)\)", run_sh, flags=re.M))
    assert {"demo", "test", "setup", "shell", "gyropto"} <= verbs, verbs
    readme = (ROOT / "README.md").read_text()
    used = set(re.findall(r"^\./run\.sh ([a-z]+)", readme, flags=re.M))
    assert {"demo", "test"} <= used and used <= verbs, (used, verbs)


def test_the_test_command_fails_when_pytest_collects_nothing():
    """pytest exits 5 when no test was collected; ``./run.sh test`` must turn that into a failure."""
    r = subprocess.run(["./run.sh", "test", "-q", "-k", "no_test_is_named_like_this_one"], cwd=ROOT,
                       capture_output=True, text=True, timeout=240)
    assert r.returncode == 1, (r.returncode, r.stdout[-2000:], r.stderr[-2000:])
    assert "pytest collected no tests" in r.stderr
