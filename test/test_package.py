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


def test_the_shell_puts_the_environment_s_python_first_after_the_user_s_bashrc(tmp_path):
    """``./run.sh shell`` is an interactive bash, which reads ~/.bashrc: one that puts another Python first on PATH
    (pyenv, conda) must not shadow the environment's."""
    other = tmp_path / "other_bin"
    other.mkdir()
    (other / "python").write_text("#!/bin/sh\necho not-the-environment\n")
    (other / "python").chmod(0o755)
    (tmp_path / ".bashrc").write_text(f'export PATH="{other}:$PATH"\n')
    r = subprocess.run(["./run.sh", "shell"], cwd=ROOT, input="command -v python\ncommand -v sim_node\necho $PATH\n",
                       capture_output=True, text=True, timeout=240, env={**os.environ, "HOME": str(tmp_path)})
    assert r.returncode == 0, (r.stdout[-2000:], r.stderr[-2000:])
    lines = r.stdout.splitlines()
    assert lines[0] == str(ROOT / ".venv" / "bin" / "python"), r.stdout
    assert lines[1] == str(ROOT / "install" / "gyropto_ros" / "lib" / "gyropto_ros" / "sim_node"), r.stdout
    assert str(other) in lines[2], r.stdout  # the user's own PATH entries stay, behind the environment's


# ---- package.xml: every import is a dependency ------------------------------------------------------------------
# Python packages by their rosdep keys (ros/rosdistro rosdep/python.yaml); a ROS package's key is its name.
ROSDEP_KEYS = {"numpy": "python3-numpy", "scipy": "python3-scipy", "yaml": "python3-yaml",
               "matplotlib": "python3-matplotlib", "numba": "python3-numba", "rosbags": "python3-rosbags-pip",
               "pytest": "python3-pytest", "hypothesis": "python3-hypothesis", "sympy": "python3-sympy"}
# ROS packages without PyPI wheels (not in this install's ament index): present on a full ROS install
ROS_WITHOUT_WHEELS = {"launch", "launch_ros"}
# dependencies nothing imports by name, and why they are there
NOT_IMPORTED = {"lifecycle_msgs": "the lifecycle services controller_node serves (through rclpy.lifecycle)",
                "python3-pytest-timeout": "pytest.ini's timeout"}
# the sweep's pip-only extras (module → the requirement that brings it): imported lazily by these modules only
SWEEP_EXTRAS = {"dask": "dask", "distributed": "distributed", "pandas": "pandas", "pyarrow": "pyarrow",
                "xarray": "xarray", "netCDF4": "netCDF4", "tqdm": "tqdm", "mhkit": "mhkit",
                "cloudpickle": "distributed"}
SWEEP_MODULES = {"gyropto_ros/jobs/sweep.py", "gyropto_ros/jobs/envelope.py", "test/test_sweep.py"}


def imports(folder: str) -> dict[str, dict[str, bool]]:
    """{top-level module: {file: imported at module level}} of every absolute import under ``folder``."""
    import sys

    found: dict[str, dict[str, bool]] = {}
    # the folder's own modules, the package, and the repository's scripts (their tests import them by path)
    local = {p.stem for f in (folder, "scripts") for p in (ROOT / f).glob("*.py")} | {"gyropto_ros"}
    for path in sorted((ROOT / folder).rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        top = {id(n) for n in tree.body}
        for node in ast.walk(tree):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module] if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module else []
            for name in names:
                root = name.split(".")[0]
                if root in sys.stdlib_module_names or root in local:
                    continue
                rel = str(path.relative_to(ROOT))
                found.setdefault(root, {})[rel] = found.get(root, {}).get(rel, False) or id(node) in top
    return found


def package_dependencies() -> dict[str, set[str]]:
    import xml.etree.ElementTree as ET

    root = ET.parse(ROOT / "package.xml").getroot()
    deps: dict[str, set[str]] = {}
    for element in root:
        deps.setdefault(element.tag, set()).add((element.text or "").strip())
    return deps


def dependency_key(module: str) -> str | None:
    """The package.xml key of an imported module; None for the sweep's pip-only extras."""
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    if module in SWEEP_EXTRAS:
        return None
    if module in ROSDEP_KEYS:
        return ROSDEP_KEYS[module]
    if module in ROS_WITHOUT_WHEELS:
        return module
    try:
        get_package_share_directory(module)
    except PackageNotFoundError:
        raise AssertionError(f"'{module}' is imported but is neither a ROS package nor in ROSDEP_KEYS: add its "
                             "rosdep key (rosdistro rosdep/python.yaml) to package.xml and ROSDEP_KEYS, or "
                             "document it as pip-only") from None
    return module


def test_every_import_of_the_package_and_its_launch_file_is_an_exec_depend():
    deps = package_dependencies()
    exec_deps = deps.get("exec_depend", set())
    missing = {}
    for folder in ("gyropto_ros", "launch"):
        for module, files in imports(folder).items():
            key = dependency_key(module)
            if key is not None and key not in exec_deps:
                missing[module] = (key, sorted(files))
    assert not missing, f"imported without an <exec_depend> in package.xml: {missing}"


def test_every_import_of_the_tests_is_a_dependency():
    deps = package_dependencies()
    known = deps.get("exec_depend", set()) | deps.get("test_depend", set())
    missing = {m: dependency_key(m) for m in imports("test") if dependency_key(m) not in known | {None}}
    assert not missing, f"imported by the tests without an <exec_depend> or <test_depend>: {missing}"


def test_every_dependency_is_used():
    deps = package_dependencies()
    used = {dependency_key(m) for folder in ("gyropto_ros", "launch", "test") for m in imports(folder)}
    unused = (deps.get("exec_depend", set()) | deps.get("test_depend", set())) - used - set(NOT_IMPORTED)
    assert not unused, f"package.xml depends on what nothing imports: {unused}"


def test_the_sweep_extras_are_imported_lazily_by_the_sweep_modules_only_and_are_pip_requirements():
    found = {**imports("gyropto_ros"), **{m: f for m, f in imports("test").items() if m in SWEEP_EXTRAS}}
    requirements = " ".join((ROOT / f).read_text() for f in ("requirements-sweep-core.txt", "requirements-sweep.txt"))
    readme = (ROOT / "README.md").read_text()
    for module, files in found.items():
        if module not in SWEEP_EXTRAS:
            continue
        assert set(files) <= SWEEP_MODULES, f"{module} is imported outside the sweep: {sorted(files)}"
        assert not any(files.values()), f"{module} is imported at module level: {sorted(files)}"
        assert re.search(rf"^{re.escape(SWEEP_EXTRAS[module])}(\[.*\])?==", requirements, flags=re.M | re.I), module
    assert "requirements-sweep.txt" in readme


def test_the_base_package_imports_without_the_sweep_extras():
    """Importing every module of gyropto_ros (the sweep's too) loads none of the sweep's extras."""
    code = ("import importlib, pkgutil, sys, gyropto_ros\n"
            "for m in pkgutil.walk_packages(gyropto_ros.__path__, 'gyropto_ros.'):\n"
            "    importlib.import_module(m.name)\n"
            f"print(sorted(set({sorted(SWEEP_EXTRAS)!r}) & {{n.split('.')[0] for n in sys.modules}}))\n")
    import sys

    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "[]", out.stdout
