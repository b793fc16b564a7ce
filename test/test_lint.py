"""The linter is part of the suite."""

import shutil
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_ruff_finds_nothing():
    ruff = shutil.which("ruff")
    assert ruff, "ruff is not installed (requirements.txt)"
    targets = [p for p in ("gyropto_ros", "test", "bench", "launch", "scripts", "setup.py") if (ROOT / p).exists()]
    r = subprocess.run([ruff, "check", *targets], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
