"""The per-frame CSVs read with the one-liners a researcher's script uses
(docs/CAPTURE_FORMAT.md, "Reading the files"), metadata lines and all."""
import numpy as np

from processing.capture import HEADER as CAPTURE_HEADER, read_capture, write_capture
from processing.core.frames import Frames
from processing.csvmeta import meta_lines, split_meta_csv
from processing.directions import WRITTEN, Directions, read_directions, write_directions


def _frames(n=12):
    rng = np.random.default_rng(1)
    return Frames(seq=np.arange(n) + 1, time_s=(np.arange(n) + 1) / 60.0, values=rng.uniform(-0.5, 0.5, (n, 15)),
                  locked=np.ones(n, bool), clipped=np.arange(n) == 3, suspect=np.zeros(n, bool))


def _directions(n=12):
    rng = np.random.default_rng(2)
    d = rng.standard_normal((n, 5, 3))
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    q = rng.standard_normal((n, 5, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return Directions(np.arange(n) + 1, np.arange(n) / 60, d, rng.uniform(0, 0.3, (n, 5)), q,
                      {"method": "pitch-roll", "conf": "1 / (1 + ...)"}, conf=rng.uniform(0, 1, (n, 5)))


def test_numpy_one_liners_read_capture_and_directions(tmp_path):
    frames = _frames()
    write_capture(tmp_path / "c.csv", frames, {"sources": ["a.wav"], "decoder": {"inverted": False}})
    write_directions(tmp_path / "d.csv", _directions())
    for name, header, n in (("c.csv", CAPTURE_HEADER, 12), ("d.csv", WRITTEN, 12)):
        p = tmp_path / name
        a = np.loadtxt(p, delimiter=",", comments="#", skiprows=1)
        assert a.shape == (n, len(header))
        g = np.genfromtxt(p, delimiter=",", names=True)
        assert g.dtype.names == tuple(header) and len(g) == n
    a = np.loadtxt(tmp_path / "c.csv", delimiter=",", comments="#", skiprows=1)
    np.testing.assert_allclose(a[:, 1], frames.time_s, atol=1e-7)
    assert a[3, CAPTURE_HEADER.index("clipped")] == 1
    # our own readers keep the metadata
    assert read_capture(tmp_path / "c.csv")[1]["decoder"] == {"inverted": False}
    assert read_directions(tmp_path / "d.csv").meta["method"] == "pitch-roll"


def test_files_with_the_metadata_above_the_header_still_read():
    lines = (meta_lines({"sources": ["a.wav"]}) + "seq,time_s\n1,0.5\n").splitlines(True)
    meta, header, rows = split_meta_csv(lines)
    assert meta == {"sources": ["a.wav"]} and header == ["seq", "time_s"] and rows == ["1,0.5\n"]
