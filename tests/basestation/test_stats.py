"""The statistics' quantiles: kept as counts, read as if every sample had been kept."""

from collections import Counter

from hypothesis import given
from hypothesis import strategies as st

from basestation.stats import counted_percentile, percentile


@given(st.lists(st.integers(0, 5000), max_size=200), st.floats(0.0, 1.0))
def test_counted_quantiles_equal_the_quantiles_of_the_samples(samples, q):
    assert counted_percentile(dict(Counter(samples)), q) == percentile(sorted(samples), q)
