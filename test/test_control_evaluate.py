"""``gyropto evaluate`` (gyropto_ros/jobs/evaluate.py): the protocol's seas, cases, targets and short runs."""

import math

import pytest

from gyropto_ros.jobs import evaluate as ev
from gyropto_ros.jobs.evaluate import CASES, Run, Sea, check_disjoint, run_policy, summarize, targets


def test_tuning_and_held_out_seas_are_disjoint_in_seeds_and_in_hs_tp():
    tuning = ev.tuning_seas() + [Sea(*s) for s in ev.EARLIER_TUNING]
    assert check_disjoint(tuning, ev.held_out_seas()) == []


def test_the_disjointness_check_finds_a_shared_seed_and_a_shared_sea():
    held = ev.held_out_seas()
    assert check_disjoint([Sea(0.35, 1.7, held[3].seed)], held) == [f"seed {held[3].seed} in both"]
    assert check_disjoint([Sea(held[0].hs, held[0].tp, 999)], held) == [f"Hs {held[0].hs:g} Tp {held[0].tp:g} in both"]


def test_the_held_out_grid_covers_weak_and_long_seas_with_one_seed_each():
    held = ev.held_out_seas()
    assert len(held) == 25 and len({s.seed for s in held}) == 25
    assert {s.hs for s in held} == {0.3, 0.4, 0.5, 0.6, 0.7} and min(s.tp for s in held) == 1.6
    assert max(s.tp for s in held) == 2.5
    assert set(ev.mismatch_seas()) <= set(held) and len(ev.mismatch_seas()) == 9


def test_by_default_every_case_runs_on_all_25_held_out_seas_and_the_subgrid_is_asked_for():
    import argparse
    parser = argparse.ArgumentParser()
    ev.add_arguments(parser)

    def seas_per_case(argv):
        args = parser.parse_args(argv)
        todo = ev.plan(args.duration, args.seas, CASES, args.mismatch_seas == "all", args.bounds)
        law = [arg for kind, arg in todo if kind == "run" and arg.policy == "law"]
        return {c.name: {r.sea for r in law if r.case == c} for c in CASES}

    held = set(ev.held_out_seas())
    assert all(seas == held for seas in seas_per_case([]).values())
    sub = seas_per_case(["--mismatch-seas", "subgrid"])
    assert sub["nominal"] == held
    assert all(seas == set(ev.mismatch_seas()) for name, seas in sub.items() if name != "nominal")
    # bounds first (the longest jobs), the four plant cases, nominal and the float cases get them, on every sea
    todo = ev.plan(120.0)
    kinds = [kind for kind, _ in todo]
    assert kinds == sorted(kinds)  # "bound" < "run"
    assert len({(arg[0], arg[1].name) for kind, arg in todo if kind == "bound"}) == 7 * 25


def test_a_set_override_is_a_number_or_a_choice_and_a_bad_one_is_refused_before_any_run(tmp_path, capsys, monkeypatch):
    import argparse
    assert ev.override_value(" 0.5") == 0.5 and ev.override_value("joint ") == "joint"
    parser = argparse.ArgumentParser()
    ev.add_arguments(parser)
    monkeypatch.setattr(ev, "evaluate", lambda *a, **k: pytest.fail("runs started"))
    for bad, why in (("law_identify_float_fit=joint_or_not", "must be one of inertia, joint"),
                     ("law_plan_every=-1", "law_plan_every"), ("no_such_gain=1", "unknown parameter")):
        args = parser.parse_args(["--seas", "tuning", "--set", bad, "--out", str(tmp_path)])
        assert ev.run(args) == 2
        assert why in capsys.readouterr().out


def test_steepness_uses_the_deep_water_peak_wavelength():
    assert Sea(0.5, 2.0, 1).steepness == pytest.approx(0.5 / (9.81 * 4.0 / (2 * math.pi)))
    assert Sea(0.3, 2.5, 1).steepness < ev.STEEPNESS_LIMIT < Sea(0.7, 1.6, 1).steepness


def test_the_fixed_sweep_has_twelve_values_with_0005_and_the_seed_value():
    assert len(ev.FIXED_SWEEP) >= 12 and 0.005 in ev.FIXED_SWEEP and 0.052 in ev.FIXED_SWEEP
    names = {c.name for c in CASES}
    assert {"c_g +20 %", "c_g -20 %", "Jp +20 %", "Jp -20 %", "driver +20 %", "driver -20 %", "noise x3",
            "jitter + 5 % drops", "float inertia +20 %", "float inertia -20 %"} <= names


def agg(ret, power):
    return {"retention": ret, "net_power": power}


def test_targets_met_only_with_margin_over_the_best_fixed_and_near_the_bound():
    fixed = ["fixed 0.005", "fixed 0.01"]
    table = {"law": agg(0.90, 4.0), "fixed 0.005": agg(0.80, 3.9), "fixed 0.01": agg(0.84, 3.5),
             "piecewise bound": agg(0.88, 4.3)}
    t = targets(table, fixed, n_dominated=3, n_seas=25)
    assert t["met"] and t["best_fixed"] == "fixed 0.01" and t["retention_margin"] == pytest.approx(0.06)
    assert not targets(table, fixed, n_dominated=4, n_seas=25)["met"]  # dominated in too many seas
    assert targets(table, fixed, n_dominated=1, n_seas=9)["dominated_allowed"] == 1
    table["fixed 0.01"] = agg(0.86, 3.5)  # margin 0.04 < 0.05
    assert not targets(table, fixed, 0, 25)["beats_best_fixed_by_0.05"]
    table["fixed 0.01"] = agg(0.84, 3.5)
    table["piecewise bound"] = agg(0.88, 4.5)  # law at 89 % of the bound's power
    assert not targets(table, fixed, 0, 25)["within_90_percent_of_bound"]
    table["piecewise bound"] = agg(0.95, 4.3)  # the bound keeps more sync
    assert not targets(table, fixed, 0, 25)["within_90_percent_of_bound"]
    table["fixed 0.005"] = agg(0.90, 4.0)  # as good on both: dominates on the aggregate
    t = targets(table, fixed, 0, 25)
    assert not t["not_dominated_on_aggregate"] and t["dominated_by"] == ["fixed 0.005"]


def row(case, sea, policy, ret, power, valid=True, steep=0.05):
    return {"case": case, "sea": sea, "policy": policy, "retention": ret, "net_power": power, "locked": ret,
            "mean_power": power, "power_cov": 0.1, "mean_cc": 0.01, "valid": valid, "steepness": steep}


def test_summary_counts_the_seas_where_a_fixed_cc_dominates_the_law():
    rs = [row("nominal", "a", "law", 0.9, 4.0), row("nominal", "a", "fixed 0.005", 0.95, 4.1),
          row("nominal", "b", "law", 0.9, 4.0), row("nominal", "b", "fixed 0.005", 0.95, 3.9)]
    s = summarize(rs)["nominal"]
    assert s["dominated_in"] == ["a"]
    assert s["table"]["best constant"]["net_power"] == pytest.approx(4.0)  # 4.1 in a, 3.9 in b


def test_a_fixed_run_under_a_driver_gain_applies_gain_times_the_command():
    driver = next(c for c in CASES if c.name == "driver +20 %")
    r = run_policy(Run(Sea(0.5, 2.05, 313), driver, "fixed", 0.01, duration=20.0))
    assert r["mean_cc"] == pytest.approx(0.012)
    assert math.isfinite(r["net_power"]) and r["policy"] == "fixed 0.01"


def test_net_power_credits_the_change_of_spin_energy():
    """Net = mean generator power + Δ(½ J2r ψ̇² + ½ Jp ϑ̇²)/T: in a sea too weak to drive the ring the
    flywheel spins down, the generator power is all drawn from storage, and the net power is about zero."""
    r = run_policy(Run(Sea(0.02, 2.5, 1), CASES[0], "fixed", 0.052, duration=30.0))
    assert r["mean_power"] > 1.0 and abs(r["net_power"]) < 0.2 * r["mean_power"]


def test_a_short_law_run_with_jitter_and_drops_keeps_sync_and_the_cc_range():
    case = next(c for c in CASES if c.jitter)
    r = run_policy(Run(Sea(0.5, 2.05, 313), case, "law", duration=25.0))
    assert r["retention"] > 0.9 and 0.005 <= min(r["trace_cc"]) and max(r["trace_cc"]) <= 0.2


def test_the_piecewise_bound_reruns_to_its_own_schedule():
    b = ev.piecewise_bound(Sea(0.5, 2.05, 313), CASES[0], 40.0)
    assert len(b["schedule"]) == 2 and set(b["schedule"]) <= set(ev.PIECEWISE_VALUES)
    again = run_policy(Run(Sea(0.5, 2.05, 313), CASES[0], "schedule", schedule=tuple(b["schedule"]), duration=40.0))
    assert again["net_power"] == pytest.approx(b["net_power"])


def test_after_takes_every_policys_metrics_over_the_later_window_only():
    sea, case = Sea(0.5, 2.05, 313), CASES[0]
    run = Run(sea, case, "fixed", 0.1, duration=60.0, after=30.0)
    result, _, omega0 = ev.simulate_run(run)
    power, stored = result.generator_power, result.model.spin_energy(result.states)
    window = ev.spin_metrics(result.t, result.ring_speed, power, stored, result.coupling_cc, omega0, after=30.0)
    late, early = run_policy(run), run_policy(Run(sea, case, "fixed", 0.1, duration=60.0))
    for key in ("retention", "net_power", "mean_power", "mean_cc"):
        assert late[key] == window[key]
    # a stiff coupling draws the seeded flywheel down and starts to slip: the later window keeps less
    assert late["retention"] < early["retention"] and late["net_power"] != early["net_power"]
    # the protocol's jobs carry it to the law's, the fixed and the bounds' runs
    todo = ev.jobs([sea], case, 60.0, bounds=True, after=30.0)
    assert {j[1].after for j in todo if j[0] == "run"} == {30.0}
    assert {j[1][4] for j in todo if j[0] == "bound"} == {30.0}
    bound = ev._job(("bound", (sea, case, 60.0, False, 30.0)))
    again = run_policy(Run(sea, case, "schedule", schedule=tuple(bound["schedule"]), duration=60.0, after=30.0))
    assert again["net_power"] == bound["net_power"] and again["retention"] == bound["retention"]


def test_after_outside_the_run_is_refused_before_any_run(tmp_path, capsys, monkeypatch):
    import argparse
    parser = argparse.ArgumentParser()
    ev.add_arguments(parser)
    monkeypatch.setattr(ev, "evaluate", lambda *a, **k: pytest.fail("runs started"))
    for after in ("5", "81", "nan"):
        assert ev.run(parser.parse_args(["--after", after, "--out", str(tmp_path)])) == 2
        assert "--after must be in [10, --duration - 40] s" in capsys.readouterr().out
    assert parser.parse_args([]).after == ev.SKIP


def test_a_search_that_predicts_with_a_wrong_model_still_advances_on_the_true_plant():
    sea, light = Sea(0.5, 2.05, 313), CASES[4]  # the Jp -20 % plant
    assert light.plant == (("inertia_flywheel_polar", 0.8),)
    own = ev.piecewise_bound(sea, light, 40.0, sync_first=True)
    same = ev.piecewise_bound(sea, light, 40.0, sync_first=True, predict_plant=light.plant)
    assert same["schedule"] == own["schedule"]
    nominal = ev.piecewise_bound(sea, CASES[0], 40.0, sync_first=True)["schedule"]
    guessed = ev.piecewise_bound(sea, light, 40.0, sync_first=True, predict_plant=())["schedule"]  # nominal model
    # the same start state, so the first choice is the nominal search's; the second is made from the light
    # plant's state after the first segment, which the nominal search never reaches
    assert guessed[0] == nominal[0] and guessed != nominal and guessed != own["schedule"]


def test_the_sync_first_pick_takes_the_most_energy_among_the_values_that_keep_the_band():
    candidates = [(1.0, 10.0, 0.005), (0.97, 12.0, 0.01), (0.80, 20.0, 0.1), (0.0, 30.0, 0.052)]
    assert ev.pick(candidates, sync_first=False) == 0.052  # energy alone
    assert ev.pick(candidates, sync_first=True) == 0.01  # within SYNC_FIRST_SLACK of the best share, most energy
    assert ev.pick([(0.5, 1.0, 0.005), (0.2, 9.0, 0.02)], sync_first=True) == 0.005


def test_the_sync_first_bound_keeps_the_band_at_least_as_well_and_reruns_to_its_schedule():
    sea = Sea(0.6, 2.05, 318)  # a sea where the energy bound leaves the band for power
    energy, sync = (ev.piecewise_bound(sea, CASES[0], 60.0, sync_first=f) for f in (False, True))
    assert sync["policy"] == "sync-first bound" and len(sync["schedule"]) == 3
    assert sync["retention"] >= energy["retention"] - 0.05 and sync["net_power"] <= energy["net_power"] + 1e-9
    again = run_policy(Run(sea, CASES[0], "sync schedule", schedule=tuple(sync["schedule"]), duration=60.0))
    assert again["net_power"] == pytest.approx(sync["net_power"])


def test_a_run_s_plan_plant_reaches_the_predictive_mode_s_model_only():
    """``Run.plan_plant`` changes the mode's model (the probes' oracle), not the simulated device: with the float's
    inertia of the model changed the choices, hence the law's run, differ; the fixed runs never see it."""
    sea, case = Sea(0.5, 2.05, 313), CASES[0]
    runs = [run_policy(Run(sea, case, "law", duration=30.0, plan_plant=plant))
            for plant in ((), (("inertia_float_lever", 0.5),))]
    assert runs[0]["mean_cc"] != pytest.approx(runs[1]["mean_cc"], rel=1e-6)
    fixed = [{k: v for k, v in run_policy(Run(sea, case, "fixed", 0.01, duration=30.0, plan_plant=plant)).items()
              if k != "seconds"} for plant in ((), (("inertia_float_lever", 0.5),))]
    assert fixed[0] == fixed[1]
