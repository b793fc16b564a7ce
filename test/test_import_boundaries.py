"""The pure core never imports rclpy; the controller node never imports the simulator's code (waves, sim): the
sea and the simulator's state stay outside it. It may build the device model (model/) of its own device file,
for the predictive mode; a static import of it would load it even without that mode, so it is imported lazily."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parent.parent / "gyropto_ros"
PURE = ["model", "waves", "control", "sim", "metrics.py", "config.py", "levels.py"]


def imported_modules(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names.update(f"{node.module}.{a.name}" for a in node.names)
    return names


def pure_files():
    for part in PURE:
        p = PKG / part
        yield from (sorted(p.rglob("*.py")) if p.is_dir() else [p])


@pytest.mark.parametrize("path", list(pure_files()), ids=lambda p: str(p.relative_to(PKG)))
def test_pure_core_does_not_import_ros(path):
    bad = {m for m in imported_modules(path)
           if m.split(".")[0] in {"rclpy", "rosidl_runtime_py", "launch", "launch_ros"}
           or m.startswith(("gyropto_ros.io", "gyropto_ros.sim_node", "gyropto_ros.controller_node",
                            "gyropto_ros.wave_node"))}
    assert not bad, f"{path.relative_to(PKG)} imports {sorted(bad)}"


def internal_closure(start: str) -> set[str]:
    """gyropto_ros modules reachable from ``start`` by static imports."""
    seen, todo = set(), [start]
    while todo:
        mod = todo.pop()
        if mod in seen:
            continue
        seen.add(mod)
        rel = Path(*mod.split(".")[1:])
        for cand in (PKG / rel.with_suffix(".py"), PKG / rel / "__init__.py"):
            if cand.is_file():
                for m in imported_modules(cand):
                    if m.startswith("gyropto_ros."):
                        parts = m.split(".")
                        for k in range(2, len(parts) + 1):
                            todo.append(".".join(parts[:k]))
                break
    return seen


def test_controller_node_imports_neither_waves_nor_sim_statically():
    reach = internal_closure("gyropto_ros.controller_node")
    bad = sorted(m for m in reach if m.startswith(("gyropto_ros.waves", "gyropto_ros.sim.")))
    assert not bad, f"controller_node reaches {bad}"


def test_controller_node_imports_neither_model_nor_waves_at_run_time():
    code = ("import sys, gyropto_ros.controller_node; "
            "bad = sorted(m for m in sys.modules if m.startswith(('gyropto_ros.model', 'gyropto_ros.waves', "
            "'gyropto_ros.sim.'))); "
            "print(bad); sys.exit(1 if bad else 0)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       cwd=PKG.parent)
    assert r.returncode == 0, r.stdout + r.stderr


def test_boundary_checker_catches_a_violation(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("import rclpy.node\nfrom gyropto_ros.model import dynamics\n")
    assert "rclpy.node" in imported_modules(bad)
    assert "gyropto_ros.model.dynamics" in imported_modules(bad)
