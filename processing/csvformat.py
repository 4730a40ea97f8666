"""Numbers to CSV text for whole tables at once: digits looked up four at a
time with array indexing, not one Python format call per value (a one-hour
capture has 4 million values; np.savetxt formats them row by row)."""
from __future__ import annotations

import numpy as np

_PAD = 0  # a byte that never occurs in the text: fields are built at a fixed width, then it is dropped
_GROUP = 4  # digits per lookup
_N = 10 ** _GROUP
_ZEROS = (np.arange(_N)[:, None] // 10 ** np.arange(_GROUP - 1, -1, -1) % 10 + ord("0")).astype(np.uint8)  # "0042"
_LEAD = _ZEROS.copy()  # "  42", "   0" -> "0" kept in the last place
for _w in range(1, _GROUP):
    _LEAD[np.arange(_N) < 10 ** (_GROUP - _w), _w - 1] = _PAD


def _digits(x: np.ndarray, keep_zeros: bool, min_width: int = 0) -> np.ndarray:
    """(n, width >= min_width) ASCII digits of non-negative int64 x. Without `keep_zeros`
    leading zeros are padded (a zero keeps one digit)."""
    top = int(x.max()) if len(x) else 0
    groups = max(-(-len(str(top)) // _GROUP), -(-min_width // _GROUP), 1)
    out = np.empty((len(x), groups * _GROUP), np.uint8)
    higher = np.zeros(len(x), bool)  # a non-zero group above this one
    for g in range(groups):
        part = (x // _N ** (groups - 1 - g)) % _N
        cols = slice(g * _GROUP, (g + 1) * _GROUP)
        if keep_zeros:
            out[:, cols] = _ZEROS[part]
        else:
            lead = _LEAD[part]
            if g < groups - 1:
                lead[part == 0, -1] = _PAD  # "   0" only in the last group
            out[:, cols] = np.where(higher[:, None], _ZEROS[part], lead)
            higher |= part != 0
    return out


def _sign(negative: np.ndarray) -> np.ndarray:
    return np.where(negative, ord("-"), _PAD).astype(np.uint8)[:, None]


def int_field(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, np.int64)
    d = _digits(np.abs(x), keep_zeros=False)
    return np.concatenate([_sign(x < 0), d], axis=1) if (x < 0).any() else d


def fixed_field(x: np.ndarray, decimals: int, nan_empty: bool = False) -> np.ndarray:
    """x with `decimals` digits after the point (like '%.{decimals}f'); with `nan_empty`
    a NaN is an empty field."""
    x = np.asarray(x, np.float64)
    blank = np.isnan(x) if nan_empty else np.zeros(x.shape, bool)
    if not np.all(np.isfinite(x) | blank):
        raise ValueError("fixed_field needs finite numbers")
    x = np.where(blank, 0.0, x)
    scaled = np.rint(np.abs(x) * 10.0 ** decimals).astype(np.int64)
    whole, frac = np.divmod(scaled, 10 ** decimals)
    point = np.full((len(x), 1), ord("."), np.uint8)
    fd = _digits(frac, keep_zeros=True, min_width=decimals)[:, -decimals:]
    out = np.concatenate([_sign((x < 0) & (scaled > 0)), _digits(whole, keep_zeros=False), point, fd], axis=1)
    out[blank] = _PAD
    return out


def table_text(fields: list[np.ndarray], line_end: bytes = b"\n") -> bytes:
    """Fields (each (n, w) from int_field/fixed_field) joined by commas, one row a line."""
    n = len(fields[0])
    widths = [f.shape[1] for f in fields]
    table = np.full((n, sum(widths) + len(fields) - 1 + len(line_end)), ord(","), np.uint8)
    at = 0
    for f, w in zip(fields, widths):
        table[:, at:at + w] = f
        at += w + 1
    table[:, -len(line_end):] = np.frombuffer(line_end, np.uint8)
    flat = table.ravel()
    return flat[flat != _PAD].tobytes()  # ASCII
