"""Flake hunt: run the tests that start ROS processes (marker ``ros``) several times in a row while busy-loop
processes load every core, and tally each test's failures.

    python scripts/flake_hunt.py --runs 10 --busy 2 [-- extra pytest arguments]

Run it from the built workspace (``./run.sh shell``). Each run's JUnit XML is kept in ``--out`` (default
``log/flake_hunt``); the tally is printed as JSON and as a table of every test that failed at least once.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# test_controller_exits' warning for an exit that hit the middleware's teardown deadlock (docs/rig.md): a pass,
# counted apart so that the hunt shows how often it happens
DEADLOCK_WARNING = "hit the middleware's teardown deadlock"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--runs", type=int, default=10)
    p.add_argument("--busy", type=int, default=2, help="busy-loop processes (default 2)")
    p.add_argument("--marker", default="ros", help="pytest -m expression (default: ros)")
    p.add_argument("--out", type=Path, default=ROOT / "log" / "flake_hunt")
    p.add_argument("pytest_args", nargs="*")
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    loads = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(args.busy)]
    runs = []
    try:
        for i in range(args.runs):
            xml = args.out / f"run{i:02d}.xml"
            t0 = time.monotonic()
            r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-m", args.marker,
                                f"--junitxml={xml}", *args.pytest_args], cwd=ROOT, capture_output=True, text=True)
            seconds = time.monotonic() - t0
            cases = ET.parse(xml).getroot().iter("testcase")
            failed = [f"{c.get('classname')}::{c.get('name')}" for c in cases
                      if c.find("failure") is not None or c.find("error") is not None]
            total = int(ET.parse(xml).getroot().find("testsuite").get("tests"))
            # pytest's warnings summary: one "UserWarning: …" line per test that saw it (then its source line)
            deadlocks = sum("UserWarning:" in line and DEADLOCK_WARNING in line for line in r.stdout.splitlines())
            runs.append({"run": i, "exit_code": r.returncode, "tests": total, "failed": failed,
                         "seconds": round(seconds, 1), "load_average": round(os.getloadavg()[0], 2),
                         "tests_with_teardown_deadlock": deadlocks})
            print(f"[flake_hunt] run {i + 1}/{args.runs}: {total} tests, {len(failed)} failed, {seconds:.0f} s, "
                  f"load {os.getloadavg()[0]:.1f}" + (f": {', '.join(failed)}" if failed else "")
                  + (f"; {deadlocks} test(s) recognised the teardown deadlock" if deadlocks else ""), flush=True)
    finally:
        for proc in loads:
            proc.kill()
    tally: dict[str, int] = {}
    for r in runs:
        for name in r["failed"]:
            tally[name] = tally.get(name, 0) + 1
    result = {"runs": runs, "busy_loops": args.busy, "marker": args.marker, "failures_by_test": tally,
              "runs_all_green": sum(not r["failed"] and r["exit_code"] == 0 for r in runs)}
    print(json.dumps(result, indent=1))
    print(f"\n{result['runs_all_green']} of {args.runs} runs all green "
          f"({runs[0]['tests'] if runs else 0} tests each, {args.busy} busy loops)")
    if tally:
        print("\n| test | failed runs |\n|---|---|")
        for name, n in sorted(tally.items(), key=lambda kv: -kv[1]):
            print(f"| {name} | {n} of {args.runs} |")
    return 0 if not tally else 1


if __name__ == "__main__":
    raise SystemExit(main())
