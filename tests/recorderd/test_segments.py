"""Segments through the real pyalsaaudio path: a ramp in, the same bytes out, at any
period/segment ratio; rotation, sidecars, header fix-up."""
from __future__ import annotations

import pytest

from recorderd.service import Service
from processing.wav import read_info

from recorderd_helpers import frame_index, joined, ramp, segments, sidecars


@pytest.mark.parametrize("period,seg_frames", [(256, 1000), (1000, 1000), (999, 4000),
                                               (4096, 777), (333, 10_000)])
def test_segments_join_byte_for_byte(alsa_file_pcm, make_config, tmp_path, period, seg_frames):
    total = 23_456
    dev = alsa_file_pcm(ramp(total + 8 * period))
    cfg = make_config(capture={"device": dev, "period_frames": period},
                      segments={"max_duration_s": seg_frames / 48000})
    assert Service(cfg, max_frames=total).run() == 0
    d = tmp_path / "segments"
    assert joined(d) == ramp(total)  # no frame lost or repeated at any boundary
    segs = segments(d)
    assert [read_info(p).n_frames for p in segs[:-1]] == [seg_frames] * (len(segs) - 1)
    assert not list(d.glob("*.part"))
    docs = sidecars(d)
    assert [s["first_frame"] for s in docs] == [i * seg_frames for i in range(len(segs))]
    assert all(s["complete"] and s["rate_hz"] == 48000 and s["format"] == "S16_LE" for s in docs)
    assert docs[0]["period_frames"] == period and docs[0]["device"] == dev


def test_segment_by_size(alsa_file_pcm, make_config, tmp_path):
    dev = alsa_file_pcm(ramp(20_000))
    cfg = make_config(capture={"device": dev, "period_frames": 500},
                      segments={"max_bytes": 44 + 4 * 3000})
    Service(cfg, max_frames=10_000).run()
    segs = segments(tmp_path / "segments")
    assert [read_info(p).n_frames for p in segs] == [3000, 3000, 3000, 1000]
    assert frame_index(joined(tmp_path / "segments")).tolist() == list(range(10_000))


def test_sidecar_times_follow_frames(alsa_file_pcm, make_config, tmp_path):
    dev = alsa_file_pcm(ramp(20_000))
    cfg = make_config(capture={"device": dev, "period_frames": 1000},
                      segments={"max_duration_s": 0.1})
    Service(cfg, max_frames=14_400).run()
    docs = sidecars(tmp_path / "segments")
    assert len(docs) == 3
    for a, b in zip(docs, docs[1:]):
        assert b["first_frame"] - a["first_frame"] == 4800
        assert b["monotonic_s"] > a["monotonic_s"]
        assert abs((b["wall_time_s"] - a["wall_time_s"]) - (b["monotonic_s"] - a["monotonic_s"])) < 0.01


def test_rotate_on_request_keeps_every_frame(make_config, tmp_path):
    from pcm_doubles import FakeClock, fake_factory
    from test_disk import Pacing
    import threading
    clock = FakeClock()
    factory, _ = fake_factory(clock, {})
    cfg = make_config(capture={"period_frames": 480})
    svc = Service(cfg, pcm_factory=Pacing(factory, {}), max_frames=300 * 480)
    svc.capture._clock = clock
    for t in (0.15, 0.35):
        threading.Timer(t, svc.request_rotate).start()  # as SIGUSR1 does
    svc.run()
    d = tmp_path / "segments"
    assert len(segments(d)) == 3
    assert frame_index(joined(d)).tolist() == list(range(300 * 480))
    docs = sidecars(d)
    assert [s["first_frame"] for s in docs][0] == 0 and all(s["complete"] for s in docs)
    # on a clock that keeps audio time, each sidecar's CLOCK_MONOTONIC time is its first
    # frame's capture time: the differences are the frames between them, to a period
    for a, b in zip(docs, docs[1:]):
        dt = (b["first_frame"] - a["first_frame"]) / 48000
        assert abs((b["monotonic_s"] - a["monotonic_s"]) - dt) <= 480 / 48000


def test_sidecars_follow_the_decoders_state(make_config, tmp_path):
    """Calibration from the next segment on; each polarity decision in the segment it came in."""
    from recorderd.capture import Granted
    from recorderd.segments import SegmentWriter
    from recorderd.writer_state import DecodeState
    cfg = make_config(segments={"max_duration_s": 0.1})
    w = SegmentWriter(cfg.segments, Granted("x", 48000, 2, "S16_LE", 1000, 4000))
    w.start()
    cal = {"identity": "board.toml:0123456789ab", "payload": "raw"}
    first = {"stream_frame": 2000, "inverted": False, "certain": False, "reversals": 0}
    then = {"stream_frame": 3000, "inverted": True, "certain": True, "reversals": 1}
    w.put(ramp(2000), 0.0, 0.0)
    w.decode_state(DecodeState(cal, first))
    w.put(ramp(1000, 2000), 0.0, 0.0)
    w.decode_state(DecodeState(cal, then))
    w.put(ramp(4000, 3000), 0.0, 0.0)
    w.close()
    docs = sidecars(tmp_path / "segments")
    assert [d["calibration"] for d in docs] == [None, cal]
    assert [d["polarity"] for d in docs] == [[first, then], [then]]
