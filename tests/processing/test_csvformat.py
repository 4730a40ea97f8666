import numpy as np
from hypothesis import given, settings, strategies as st

from processing.csvformat import fixed_field, int_field, table_text


def text(fields, **kw):
    return table_text(fields, **kw).decode().splitlines()


@given(st.lists(st.floats(-1e6, 1e6, allow_nan=False), min_size=1, max_size=30), st.integers(1, 9))
@settings(max_examples=60, deadline=None)
def test_fixed_field_reads_back_to_its_decimals(values, decimals):
    x = np.array(values)
    back = np.array([float(v) for v in text([fixed_field(x, decimals)])])
    assert np.all(np.abs(back - x) <= 0.5 * 10.0 ** -decimals * (1 + 1e-9) + 1e-9 * np.abs(x))
    assert all(len(v.split(".")[1]) == decimals for v in text([fixed_field(x, decimals)]))


def test_small_fractions_keep_their_leading_zeros():
    # every fraction below 0.001: the digits must still fill all the decimals
    assert text([fixed_field(np.array([0.0005, 1.0000003, 0.0]), 7)]) == ["0.0005000", "1.0000003", "0.0000000"]


def test_empty_fields_and_line_ends():
    rows = text([int_field(np.array([3, -12])), fixed_field(np.array([np.nan, 0.25]), 3, nan_empty=True)])
    assert rows == ["3,", "-12,0.250"]
    assert table_text([int_field(np.array([1, 2]))], line_end=b"\r\n") == b"1\r\n2\r\n"
