"""scripts/stall_probe.py: the seas it picks and one short run's row."""

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "scripts"))

import stall_probe  # noqa: E402


def test_the_seas_are_those_at_the_asked_hs_and_tp():
    held = stall_probe.chosen_seas("held-out", [0.3, 0.4], [2.275, 2.5], [])
    assert sorted((s.hs, s.tp, s.seed) for s in held) == [(0.3, 2.275, 304), (0.3, 2.5, 305), (0.4, 2.275, 309),
                                                          (0.4, 2.5, 310)]
    tuning = stall_probe.chosen_seas("tuning", [0.35], [2.4], [1, 3])
    assert [(s.hs, s.tp, s.seed) for s in tuning] == [(0.35, 2.4, 1), (0.35, 2.4, 3)]
    assert stall_probe.chosen_seas("tuning", [0.3], [2.4], [1]) == []  # not a tuning Hs


def test_a_short_run_gives_each_policy_s_ring_speed_beside_omega0(tmp_path, capsys):
    out = tmp_path / "probe.json"
    assert stall_probe.main(["--seas", "tuning", "--hs", "0.35", "--tp", "2.4", "--seeds", "1", "--cases",
                             "nominal", "--fixed", "0.005", "--duration", "12", "--after", "10", "--workers", "1",
                             "--out", str(out)]) == 0
    rows = json.loads(out.read_text())["runs"]
    assert [r["policy"] for r in rows] == ["law", "fixed 0.005"]
    fixed = rows[1]
    assert fixed["applied_cc"] == pytest.approx(0.005)
    assert 0.0 < fixed["ring"] < 2.0 * fixed["omega0"] and 0.0 <= fixed["retention"] <= 1.0
    assert "| Hs 0.35 Tp 2.4 s1 | nominal | law |" in capsys.readouterr().out


@pytest.mark.parametrize("argv, message", [(["--after", "600"], "--after 600 must be in"),
                                           (["--hs", "0.9"], "no held-out sea at Hs"),
                                           (["--cases", "bogus"], "unknown case")])
def test_bad_arguments_are_the_parser_s_errors(argv, message, capsys):
    with pytest.raises(SystemExit):
        stall_probe.main(argv)
    assert message in capsys.readouterr().err
