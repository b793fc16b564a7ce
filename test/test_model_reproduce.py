"""``gyropto reproduce``: the seed's four figures as PNG and a summary table whose targets hold."""

import json

import yaml

from gyropto_ros.cli import main
from gyropto_ros.config import config_dir

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
CASES = ("3dof_harmonic", "3dof_two_harmonic", "4dof_harmonic", "4dof_two_harmonic")


def test_reproduce_writes_four_figures_and_a_summary_with_every_target_passed(tmp_path):
    rc = main(["reproduce", "--out", str(tmp_path)])
    for case in CASES:
        png = tmp_path / f"{case}.png"
        assert png.read_bytes()[:8] == PNG_MAGIC and png.stat().st_size > 20_000
    table = (tmp_path / "summary.md").read_text()
    rows = [ln for ln in table.splitlines() if ln.startswith("| ") and ln.split("|")[1].strip() in CASES]
    assert len(rows) == 4 and "FAIL" not in table and table.count("PASS") == 8
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert 35.0 <= summary["3dof_two_harmonic"]["sync_lost_at"] <= 65.0
    assert summary["4dof_two_harmonic"]["sync_lost_at"] is None
    assert rc == 0


def test_reproduce_reports_failure_when_the_generator_is_outside_the_lock_window(tmp_path):
    data = yaml.safe_load((config_dir() / "gyropto.yaml").read_text())
    data["pto"]["generator_cg"] = 1.5e-3  # > Jp ω0 Φc / N: no harmonic lock (docs/model.md §5)
    device = tmp_path / "gyropto.yaml"
    device.write_text(yaml.safe_dump(data))
    rc = main(["reproduce", "--out", str(tmp_path / "out"), "--device", str(device)])
    table = (tmp_path / "out" / "summary.md").read_text()
    assert "FAIL ring mean 3.14" in table
    assert rc == 1
