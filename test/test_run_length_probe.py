"""scripts/run_length_probe.py: the protocol's quantities at one cut of the long runs."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "scripts"))

import run_length_probe  # noqa: E402


def rows(values):
    """{(sea, policy): {cut: (retention, net power)}} → the probe's rows of case "nominal"."""
    return [{"case": "nominal", "sea": s, "policy": p,
             "at": {cut: {"retention": r, "net_power": w} for cut, (r, w) in at.items()}}
            for (s, p), at in values.items()]


def test_the_verdict_at_a_cut_is_the_protocols_on_those_runs():
    runs = rows({
        ("a", "law"): {"120": (0.9, 5.0), "240": (0.8, 5.0)},
        ("a", "fixed 0.005"): {"120": (0.8, 3.0), "240": (0.8, 3.0)},  # at 240 s: as good on retention, less power
        ("a", "fixed 0.01"): {"120": (0.7, 4.0), "240": (0.6, 4.0)},
        ("b", "law"): {"120": (0.6, 4.0), "240": (0.6, 4.0)},
        ("b", "fixed 0.005"): {"120": (0.9, 3.0), "240": (0.9, 3.0)},
        ("b", "fixed 0.01"): {"120": (0.6, 4.0), "240": (0.5, 4.0)},  # at 120 s: equal on both, so it dominates
    })
    v = run_length_probe.verdicts(runs, "nominal", "120")
    assert v["law"] == pytest.approx({"retention": 0.75, "net_power": 4.5})
    assert v["best_fixed"] == "fixed 0.005"  # the best by mean retention: 0.85 against 0.65
    assert v["best"] == pytest.approx({"retention": 0.85, "net_power": 3.0})
    assert v["retention_lead"] == pytest.approx(-0.10) and v["power_lead"] == pytest.approx(1.5)
    assert (v["dominated"], v["seas"]) == (1, 2)
    v = run_length_probe.verdicts(runs, "nominal", "240")
    assert v["law"] == pytest.approx({"retention": 0.70, "net_power": 4.5})
    assert v["retention_lead"] == pytest.approx(-0.15)
    assert v["dominated"] == 0


def test_cuts_outside_the_run_are_refused(capsys):
    with pytest.raises(SystemExit):
        run_length_probe.main(["--duration", "120", "--cuts", "120", "240"])
    assert "every cut must be in" in capsys.readouterr().err
