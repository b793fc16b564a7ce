"""The site's scatter diagram (config/scatter_north_atlantic.yaml), its selection and Froude scaling."""

import numpy as np
import pytest

from gyropto_ros.config import ConfigError
from gyropto_ros.waves.scatter import FroudeScale, jonswap_period_ratios, load_scatter

# The published table's own totals (IACS Rec. 34 Table 1, SUM column and last row)
ROW_SUMS = (3050, 22575, 23810, 19128, 13289, 8328, 4806, 2586, 1309, 626, 285, 124, 51, 21, 8, 3, 1)
COLUMN_SUMS = (0, 0, 1, 165, 2091, 9280, 19922, 24879, 20870, 12898, 6245, 2479, 837, 247, 66, 16, 3, 1)


def test_the_table_matches_its_published_row_and_column_totals():
    s = load_scatter()
    assert s.hs.tolist() == [0.5 + k for k in range(17)] and s.tz.tolist() == [1.5 + k for k in range(18)]
    np.testing.assert_allclose(s.occurrence.sum(axis=1), ROW_SUMS, atol=0.6)
    np.testing.assert_allclose(s.occurrence.sum(axis=0), COLUMN_SUMS, atol=0.6)
    assert s.total == pytest.approx(100000, abs=1)


def test_selection_and_merging_keep_the_occurrence_and_report_the_coverage():
    s = load_scatter()
    one = s.select((0.0, 10.0), (4.0, 14.0))
    two = s.select((0.0, 10.0), (4.0, 14.0), merge=2)
    assert one.occurrence.shape == (10, 10) and two.occurrence.shape == (5, 5)
    assert two.total == pytest.approx(one.total) and one.coverage == pytest.approx(0.992, abs=0.001)
    assert two.hs.tolist() == [1.0, 3.0, 5.0, 7.0, 9.0] and two.tz_width == 2.0
    assert two.fraction().sum() == pytest.approx(one.coverage)
    with pytest.raises(ConfigError, match="blocks of 3"):
        s.select((0.0, 10.0), (4.0, 14.0), merge=3)


@pytest.mark.parametrize("gamma", [1.0, 3.3, 5.0])
def test_jonswap_period_ratios_match_the_published_fit(gamma):
    # Tz/Tp = 0.6673 + 0.05037 γ − 0.006230 γ² + 0.0003341 γ³ (DNV-RP-C205 §3.5.5, a fit to the JONSWAP form)
    fit = 0.6673 + 0.05037 * gamma - 0.006230 * gamma ** 2 + 0.0003341 * gamma ** 3
    r = jonswap_period_ratios(gamma)
    assert 1.0 / r["tp_over_tz"] == pytest.approx(fit, rel=0.006)
    assert 0.85 < r["te_over_tz"] / r["tp_over_tz"] < 0.92  # Te/Tp: 0.857 (PM) … 0.9 (γ 3.3) and above


def test_froude_scale_factors():
    f = FroudeScale(25.0, 1000.0, 1025.0)
    assert f.length == 1 / 25 and f.time == pytest.approx(0.2)
    assert f.power_to_full == pytest.approx(25 ** 3.5 * 1.025)
