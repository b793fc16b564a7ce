"""launch/gyropto.launch.py (launch is not installable here): parsed, not run. It must start exactly the
package's node executables, each with its existing parameter file."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LAUNCH = ROOT / "launch" / "gyropto.launch.py"


def node_calls():
    tree = ast.parse(LAUNCH.read_text())
    for call in ast.walk(tree):
        if isinstance(call, ast.Call) and getattr(call.func, "id", None) == "Node":
            kw = {k.arg: k.value for k in call.keywords}
            files = [c.value for c in ast.walk(kw["parameters"])
                     if isinstance(c, ast.Constant) and isinstance(c.value, str) and c.value.endswith(".yaml")]
            yield kw["package"].value, kw["executable"].value, files


def test_launch_starts_exactly_the_node_executables():
    calls = list(node_calls())
    assert {c[0] for c in calls} == {"gyropto_ros"}
    assert sorted(c[1] for c in calls) == ["controller_node", "sim_node", "wave_node"]


def test_launch_parameter_files_exist_in_config():
    for _, exe, files in node_calls():
        assert files, f"{exe} has no parameter file"
        for f in files:
            assert (ROOT / "config" / f).is_file(), f"{exe}: config/{f} does not exist"
