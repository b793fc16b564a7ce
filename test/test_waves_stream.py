"""waves.SampleStream: what the wave node publishes for each clock reading (pure, no ROS)."""

import numpy as np
import pytest

from gyropto_ros.config import ConfigError
from gyropto_ros.waves import MeasuredRecord, load_sea_state, regular
from gyropto_ros.waves.stream import NS, SampleStream

MS = 1_000_000


def test_stamps_are_exact_multiples_of_the_sample_period_in_integer_ns():
    stream = SampleStream(regular(2.0, 0.1), 50.0, 8.0)
    batch = stream.update(0)
    assert batch.stamps.dtype == np.int64
    np.testing.assert_array_equal(batch.stamps, np.arange(0, 401) * 20 * MS)


def test_samples_are_the_sea_at_their_stamps():
    sea = load_sea_state("jonswap_default")
    stream = SampleStream(sea, 50.0, 8.0)
    batch = stream.update(0)
    np.testing.assert_array_equal(batch.elevation, sea.elevation(batch.stamps * 1e-9))


def test_each_clock_update_publishes_up_to_clock_plus_horizon_and_nothing_twice():
    stream = SampleStream(regular(2.0, 0.1), 50.0, 8.0)
    seen = list(stream.update(0).stamps)
    for now in range(5 * MS, 10 * NS, 5 * MS):  # a 200 Hz clock
        batch = stream.update(now)
        seen.extend(batch.stamps)
        assert seen[-1] <= now + 8 * NS
        assert seen[-1] >= now + 8 * NS - 20 * MS
        assert batch.event is None
    assert np.all(np.diff(seen) == 20 * MS)


def test_non_divisor_rate_gives_floor_ns_stamps_and_a_deterministic_grid():
    stream = SampleStream(regular(2.0, 0.1), 30.0, 1.0)
    stamps = stream.update(0).stamps
    np.testing.assert_array_equal(stamps, (np.arange(0, 31) * NS) // 30)


def test_time_going_back_restarts_the_stream_and_says_so():
    stream = SampleStream(regular(2.0, 0.1), 50.0, 2.0, history=0.5)
    stream.update(0)
    stream.update(10 * NS // 10)
    batch = stream.update(0)
    assert "jumped back" in batch.event
    assert batch.stamps[0] == 0  # now − history < 0: the stream starts at 0
    for now in range(NS // 10, 5 * NS + 1, NS // 10):
        assert stream.update(now).event is None
    batch = stream.update(3 * NS)
    assert batch.stamps[0] == 3 * NS - NS // 2 and batch.stamps[-1] == 5 * NS
    assert stream.restarts == 2


def test_a_forward_leap_resumes_at_now_minus_history_without_back_filling():
    stream = SampleStream(regular(2.0, 0.1), 50.0, 2.0, history=0.5)
    stream.update(0)
    batch = stream.update(100 * NS)
    assert "jumped forward" in batch.event
    assert batch.stamps[0] == 100 * NS - NS // 2 and batch.stamps[-1] == 102 * NS


def test_start_time_and_origin_shift_the_stream():
    sea = regular(2.0, 0.1, ramp_duration=2.0)
    stream = SampleStream(sea, 50.0, 1.0, start_time=3.0, origin_ns=1_000 * NS)
    batch = stream.update(stream.start_ns)
    assert batch.stamps[0] == 1_003 * NS and batch.stamps[-1] == 1_004 * NS
    np.testing.assert_allclose(batch.elevation, sea.elevation(np.arange(150, 201) / 50.0), rtol=0, atol=1e-15)


def test_a_measured_record_ends_once_with_an_event():
    t = np.arange(0.0, 3.0 + 1e-9, 0.01)
    record = MeasuredRecord(t, 0.1 * np.cos(np.pi * t), sample_rate=50.0)
    stream = SampleStream(record, 50.0, 1.0)
    assert stream.update(0).event is None
    batch = stream.update(2 * NS)
    assert batch.stamps[-1] == 3 * NS and "record ended" in batch.event
    assert stream.update(2 * NS + 5 * MS).event is None


@pytest.mark.parametrize("kwargs, key", [
    (dict(sample_rate=0.0, preview_horizon=1.0), "sample_rate"),
    (dict(sample_rate=50.0, preview_horizon=-1.0), "preview_horizon"),
    (dict(sample_rate=50.0, preview_horizon=1.0, history=float("nan")), "history"),
])
def test_invalid_stream_parameters_are_refused(kwargs, key):
    with pytest.raises(ConfigError, match=key):
        SampleStream(regular(2.0, 0.1), **kwargs)


def test_a_first_update_long_after_start_time_does_not_back_fill():
    stream = SampleStream(regular(2.0, 0.1), 50.0, 2.0, history=0.5)
    batch = stream.update(600 * NS)  # e.g. the first subscriber came 10 min after start-up
    assert batch.stamps[0] == 600 * NS - NS // 2 and batch.stamps[-1] == 602 * NS
    assert batch.event is None


def test_window_re_sends_what_was_published_from_now_minus_history():
    sea = regular(2.0, 0.1)
    stream = SampleStream(sea, 50.0, 2.0, history=0.5)
    assert stream.window(0).stamps.size == 0  # nothing published yet
    first = stream.update(0)
    again = stream.window(0)
    np.testing.assert_array_equal(again.stamps, first.stamps)
    np.testing.assert_array_equal(again.elevation, first.elevation)
    assert "re-sent" in again.event
    stream.update(NS)
    later = stream.window(NS)
    assert later.stamps[0] == NS // 2 and later.stamps[-1] == 3 * NS
    assert stream.update(NS).stamps.size == 0  # the window does not move the stream
