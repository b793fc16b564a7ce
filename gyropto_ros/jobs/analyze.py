"""``gyropto analyze BAG``: the main job's summary and plots, from any rosbag2 bag of the topic contract
(a rig recording as much as a simulation).

Needed in the bag: ``joint_states`` or ``sim/truth`` (speeds), ``generator/power`` and
``coupling/cc_command``; used when present: the ``coupling`` entry of joint_states (the applied c_c; without
it the command stands in), ``sim/truth`` (noise-free speeds, true slip), ``controller/estimate`` (estimated
slip), ``wave/description`` (ω0). A bag that lacks what
is needed, or that is truncated or corrupt, is a one-line error and exit code 2.

The time base is the joint_states (or truth) ``header.stamp``; topics without a header are placed on it
through their receive stamps, then sampled onto it (nearest within half a period, else the last value).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from gyropto_ros.jobs.report import RunRecord, format_summary, summarize, write_plots

EXIT_BAD_BAG = 2


class AnalyzeError(ValueError):
    """The bag cannot give a run record; the message says what is missing."""


def add_arguments(p):
    p.add_argument("bag", type=Path, help="rosbag2 bag folder")
    p.add_argument("--out", type=Path, default=None, help="output folder (default <bag>_analysis)")
    p.add_argument("--omega0", type=float, default=None,
                   help="wave (peak) frequency ω0 [rad/s] for sync (default: from wave/description)")
    p.add_argument("--after", type=float, default=0.0, help="judge the run from this many s after its start")


def _topics():
    from gyropto_ros.io import contract

    a = contract.absolute
    return {name: a(getattr(contract, name)) for name in (
        "JOINT_STATES", "SIM_TRUTH", "GENERATOR_POWER", "CC_COMMAND", "CONTROLLER_ESTIMATE",
        "WAVE_DESCRIPTION")}


def _stamp(msg) -> float:
    from gyropto_ros.io.convert import stamp_seconds

    return stamp_seconds(msg.header.stamp)


def _joint(msgs, name: str, field: str) -> np.ndarray:
    """One joint's field over a list of JointState messages (NaN where it is absent)."""
    out = np.full(len(msgs), np.nan)
    for k, m in enumerate(msgs):
        try:
            i = list(m.name).index(name)
            out[k] = getattr(m, field)[i]
        except (ValueError, IndexError):
            pass
    return out


def _speed(t, msgs, name: str) -> np.ndarray:
    """The joint's velocity; if the messages carry only positions, their time derivative."""
    v = _joint(msgs, name, "velocity")
    if np.isfinite(v).any():
        return v
    pos = _joint(msgs, name, "position")
    if np.isfinite(pos).sum() >= 2:
        return np.gradient(np.unwrap(pos), t)
    return v


def _sample(t: np.ndarray, ts: np.ndarray, xs: np.ndarray) -> np.ndarray:
    """``xs`` at times ``ts`` sampled onto ``t``: the nearest sample within half a period after, else the
    last one before (NaN before the first)."""
    if ts.size == 0:
        return np.full(t.shape, np.nan)
    order = np.argsort(ts, kind="stable")
    ts, xs = ts[order], xs[order]
    half = 0.5 * float(np.median(np.diff(t))) if t.size >= 2 else 0.0
    idx = np.searchsorted(ts, t + half, side="right") - 1
    out = np.where(idx >= 0, xs[np.clip(idx, 0, None)], np.nan)
    return out.astype(float)


def _omega0(description_msgs) -> float | None:
    def find(obj):
        if isinstance(obj, dict):
            for k, v in obj.items():
                if k == "peak_frequency" and isinstance(v, (int, float)) and v > 0:
                    return float(v)
                found = find(v)
                if found is not None:
                    return found
        elif isinstance(obj, list):
            for v in obj:
                found = find(v)
                if found is not None:
                    return found
        return None

    for _, msg in reversed(description_msgs):
        try:
            value = find(json.loads(msg.data))
        except (ValueError, AttributeError):
            continue
        if value is not None:
            return value
    return None


def record_from_bag(path, omega0: float | None = None) -> RunRecord:
    """Read a contract bag into a RunRecord. Raises BagError (unreadable bag) or AnalyzeError (it lacks
    needed topics; the message lists them)."""
    from gyropto_ros.io import bags, contract

    path = Path(path)
    top = _topics()
    info = bags.bag_info(path)
    have = {name for name, t in info.topics.items() if t.count > 0}
    missing = []
    if top["JOINT_STATES"] not in have and top["SIM_TRUTH"] not in have:
        missing.append(f"{top['JOINT_STATES']} or {top['SIM_TRUTH']}")
    missing += [top[k] for k in ("GENERATOR_POWER", "CC_COMMAND") if top[k] not in have]
    if missing:
        raise AnalyzeError(f"bag {path}: missing contract topics (absent or empty): {', '.join(missing)}; "
                           f"it has {', '.join(sorted(have)) or 'no messages'}")
    data = bags.read_topics(path, list(top.values()))

    truth = data.get(top["SIM_TRUTH"], [])
    base_key = "JOINT_STATES" if top["JOINT_STATES"] in data else "SIM_TRUTH"
    base = data[top[base_key]]
    bag_t = np.array([s for s, _ in base], dtype=float) * 1e-9
    head_t = np.array([_stamp(m) for _, m in base])
    # header stamps are the run's time when they move forward; a time jump (sim reset, looped bag) keeps
    # the samples that advance time; headers that stay put (unstamped) fall back to receive stamps
    use_headers = head_t.size >= 2 and np.mean(np.diff(head_t) > 0) > 0.9
    if use_headers:
        keep = np.concatenate(([True], head_t[1:] > np.maximum.accumulate(head_t)[:-1]))
        base = [b for b, k in zip(base, keep, strict=True) if k]
        bag_t, head_t = bag_t[keep], head_t[keep]
    t = head_t if use_headers else bag_t
    t0 = t[0]

    def run_time(stamps_ns):
        """Receive stamps [ns] of header-less topics → the run's time base."""
        s = np.asarray(stamps_ns, dtype=float) * 1e-9
        if not use_headers:
            return s
        order = np.argsort(bag_t)
        return np.interp(s, bag_t[order], t[order])

    def scalar(key):
        msgs = data.get(top[key], [])
        values = np.array([m.data for _, m in msgs], dtype=float)
        if truth and len(msgs) == len(truth) and use_headers:
            # a lockstep recording: the k-th power is published with the k-th sim/truth sample and
            # the k-th command answers it; by index is exact, receive times mapped to sim time are not
            return _sample(t, np.array([_stamp(m) for _, m in truth]), values)
        return _sample(t, run_time([s for s, _ in msgs]), values)

    if truth:
        truth_t = np.array([_stamp(m) for _, m in truth]) if use_headers else run_time([s for s, _ in truth])
        truth_msgs = [m for _, m in truth]

        def truth_speed(name):
            return _sample(t, truth_t, _joint(truth_msgs, name, "velocity"))

        ring, flywheel, spin = (truth_speed(n) for n in (contract.RING, contract.FLYWHEEL, contract.SPIN_AXIS))
        slip_true = flywheel - spin
        source = "speeds from sim/truth"
    else:
        base_msgs = [m for _, m in base]
        ring, flywheel, spin = (_speed(t, base_msgs, n) for n in (contract.RING, contract.FLYWHEEL, contract.SPIN_AXIS))
        slip_true = None
        source = f"speeds from {top[base_key]}"

    estimate = data.get(top["CONTROLLER_ESTIMATE"], [])
    slip_estimate = None
    if estimate:
        est_t = (np.array([_stamp(m) for _, m in estimate]) if use_headers
                 else run_time([s for s, _ in estimate]))
        slip_estimate = _sample(t, est_t, _joint([m for _, m in estimate], "slip", "velocity"))
        if not np.isfinite(slip_estimate).any():
            slip_estimate = None

    cc_command = scalar("CC_COMMAND")
    cc_applied = _joint([m for _, m in base], contract.COUPLING, "effort")  # on the base's own time line
    if not np.isfinite(cc_applied).any():  # a rig that does not report it: the command stands in
        cc_applied = cc_command
        source += "; no applied c_c in joint_states: the command stands in"

    if omega0 is None:
        omega0 = _omega0(data.get(top["WAVE_DESCRIPTION"], []))
    return RunRecord(
        t=t - t0, ring_speed=ring, flywheel_speed=flywheel, generator_power=scalar("GENERATOR_POWER"),
        cc_command=cc_command, cc_applied=cc_applied, omega0=omega0,
        spin_axis_speed=spin if np.isfinite(spin).any() else None, slip_estimate=slip_estimate,
        slip_true=slip_true, source=f"{path} ({source})")


def run(args) -> int:
    from gyropto_ros.io.bags import BagError

    try:
        record = record_from_bag(args.bag, omega0=args.omega0)
        summary = summarize(record, after=args.after)
    except (BagError, AnalyzeError, ValueError) as exc:
        print(f"gyropto analyze: {exc}", file=sys.stderr)
        return EXIT_BAD_BAG
    out = args.out or args.bag.parent / f"{args.bag.name}_analysis"
    print(format_summary(summary))
    plots = write_plots(record, out)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(f"plots: {', '.join(str(p) for p in plots)}\nsummary: {out / 'summary.json'}")
    if record.omega0 is None:
        print("note: no ω0 (no wave/description in the bag, no --omega0): sync not judged")
    return 0
