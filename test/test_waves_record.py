"""waves.MeasuredRecord: a (t, η) CSV read, checked line by line, and resampled with a bounded error."""

import numpy as np
import pytest

from gyropto_ros.config import ConfigError
from gyropto_ros.waves import MeasuredRecord, harmonics

SEA = harmonics([(np.pi, 0.10, 0.0), (0.8 * np.pi, 0.08, 0.7), (3 * np.pi, 0.01, 1.0)])
M2 = float(np.sum(SEA.amplitude * SEA.omega ** 2))  # ≥ max |η''| [m/s²]
M4 = float(np.sum(SEA.amplitude * SEA.omega ** 4))  # ≥ max |η⁗| [m/s⁴]


def irregular_times(step, duration=60.0, seed=0):
    """A probe's clock: nominal ``step`` with ±20 % jitter (so the mesh ratio stays near 1)."""
    rng = np.random.default_rng(seed)
    n = int(round(duration / step))
    return np.arange(n) * step + rng.uniform(-0.2, 0.2, n) * step


def write_csv(path, t, eta, header="t,eta"):
    lines = [header] if header else []
    lines += [f"{float(a)!r},{float(b)!r}" for a, b in zip(t, eta, strict=True)]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("step", [0.01, 0.02, 0.04])
def test_linear_resampling_error_is_below_h_squared_over_8_times_max_curvature(step, tmp_path):
    t = irregular_times(step)
    record = MeasuredRecord.from_csv(write_csv(tmp_path / "probe.csv", t, SEA.elevation(t)), 50.0, "linear")
    error = np.max(np.abs(record.samples - SEA.elevation(record.time)))
    bound = record.max_step ** 2 / 8 * M2
    assert error <= bound
    assert error > 0.2 * bound  # the bound is not vacuous: measured 0.41–0.86 of it


@pytest.mark.parametrize("step", [0.01, 0.02, 0.04])
def test_cubic_resampling_error_is_below_5_over_384_h4_max_fourth_derivative(step, tmp_path):
    t = irregular_times(step)
    record = MeasuredRecord.from_csv(write_csv(tmp_path / "probe.csv", t, SEA.elevation(t)), 50.0)
    error = np.max(np.abs(record.samples - SEA.elevation(record.time)))
    assert error <= 5.0 / 384.0 * record.max_step ** 4 * M4  # measured 0.10–0.68 of it


def test_resampled_grid_is_k_over_rate_inside_the_record(tmp_path):
    t = irregular_times(0.01, duration=10.0) + 0.013
    record = MeasuredRecord.from_csv(write_csv(tmp_path / "probe.csv", t, SEA.elevation(t)), 50.0)
    k = np.rint(record.time * 50.0)
    np.testing.assert_allclose(record.time, k / 50.0, rtol=0, atol=1e-12)
    assert record.time[0] >= record.start and record.time[-1] <= record.end
    assert record.time[0] - record.start < 0.02 and record.end - record.time[-1] < 0.02


def test_elevation_outside_the_record_is_an_error_not_an_extrapolation():
    t = np.linspace(0.0, 5.0, 501)
    record = MeasuredRecord(t, SEA.elevation(t))
    with pytest.raises(ValueError, match="outside the record"):
        record.elevation(5.01)
    assert record.elevation(2.5) == pytest.approx(SEA.elevation(2.5), abs=1e-6)


def _csv_with(tmp_path, replace_line, text):
    t = np.round(np.arange(0.0, 1.0, 0.01), 2)
    lines = ["t,eta"] + [f"{a},{0.01 * a}" for a in t]
    lines[replace_line - 1] = text
    p = tmp_path / "bad.csv"
    p.write_text("\n".join(lines) + "\n")
    return p


@pytest.mark.parametrize("line, text, words", [
    (7, "0.05,nan", ["line 7", "eta = nan", "finite"]),
    (9, "inf,0.0", ["line 9", "t = inf"]),
    (12, "0.05,0.0", ["line 12", "not after", "line 11", "increase"]),
    (30, "0.28,0.1,7", ["line 30", "3 columns"]),
    (40, "0.38;0.1", ["line 40", "not two numbers"]),
])
def test_bad_csv_lines_are_refused_naming_the_line(tmp_path, line, text, words):
    with pytest.raises(ConfigError) as info:
        MeasuredRecord.from_csv(_csv_with(tmp_path, line, text))
    for word in words:
        assert word in str(info.value)
    assert "bad.csv" in str(info.value)


def test_a_gap_in_time_is_refused_naming_the_line_after_it(tmp_path):
    t = np.round(np.arange(0.0, 1.0, 0.01), 2)
    t[18:] += 0.05  # the 19th sample (line 20, after the header) comes 0.06 s after the 18th
    p = write_csv(tmp_path / "gap.csv", t, 0.01 * t)
    message = r"gap\.csv, line 20: gap of 0\.06 s after t = 0\.17 s exceeds 3 × the median"
    with pytest.raises(ConfigError, match=message):
        MeasuredRecord.from_csv(p)


def test_comments_blank_lines_and_no_header_are_accepted(tmp_path):
    p = tmp_path / "probe.csv"
    p.write_text("# probe 3, 2026-11-02\n\n" + "\n".join(f"{0.01 * i},{0.001 * i}" for i in range(100)) + "\n")
    record = MeasuredRecord.from_csv(p, 50.0, "linear")
    np.testing.assert_allclose(record.samples, 0.1 * record.time, atol=1e-15)


def test_unreadable_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        MeasuredRecord.from_csv(tmp_path / "missing.csv")


def test_describe_is_json_able_and_names_the_source(tmp_path):
    import json

    t = irregular_times(0.01, duration=5.0)
    p = write_csv(tmp_path / "probe.csv", t, SEA.elevation(t))
    d = json.loads(json.dumps(MeasuredRecord.from_csv(p).describe()))
    assert d["kind"] == "measured_record" and d["source"].endswith("probe.csv") and d["method"] == "cubic"
