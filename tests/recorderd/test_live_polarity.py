"""On device, an inverting recorder where the polarity cannot be told from the signal (issue 13):
a board whose sensor 3 y axis never moves, so input 7 sits as still as the reference. With
`decode.inverted = "auto"` the decoder stays uncertain: every frame it sends carries
POLARITY_UNCERTAIN (none is good), the hello and the sidecar say so. With `"yes"` the frames
are good and equal the simulator's truth."""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from processing.core.wire import LOCKED, POLARITY_UNCERTAIN, UNCALIBRATED
from processing.receive import Receiver
from recorderd.service import Service
from recorderd_helpers import collecting_decoder, segments

RATE = 48000


@pytest.fixture(scope="module")
def inverted_recording():
    from processing.simulate.board import make_board
    from processing.simulate.render import render_linein
    from processing.simulate.scenes import tumbling_trajectory
    from processing.simulate.settings import LineInSettings
    board = make_board(11)
    sens = board.sens_v_per_g.copy()
    sens[7] = 0.0  # sensor 3 y reads its zero-g level whatever the motion
    board = dataclasses.replace(board, sens_v_per_g=sens)
    s = LineInSettings(duration_s=6.0, invert=True, seed=5)
    audio, truth = render_linein(s, tumbling_trajectory(np.random.default_rng([5, 7]), 6.0), board)
    raw = np.round(audio * 32768).clip(-32768, 32767).astype("<i2").tobytes()  # int16 already
    return raw, len(audio), truth


def _run(inverted, recording, alsa_file_pcm, make_config, monkeypatch, tmp_path):
    import recorderd.live as live
    raw, n, _ = recording
    monkeypatch.setattr(live, "QUEUE_S", 60.0)  # the file PCM runs faster than real time
    dev = alsa_file_pcm(raw + bytes(8192 * 4), f"inv_{inverted}")
    got = []
    collecting_decoder(monkeypatch, got)
    cfg = make_config(capture={"device": dev, "period_frames": 1024},
                      decode={"enabled": True, "send_late_frames": True, "inverted": inverted})
    svc = Service(cfg, max_frames=n)
    assert svc.run() == 0
    rx = Receiver(datagrams=True)
    for w in got:
        rx.feed(w)
    frames = rx.frames
    side = [json.loads(p.with_suffix(".json").read_text()) for p in segments(tmp_path / "segments")]
    return frames, rx, side


def test_inverted_yes_decodes_right_where_auto_is_unsure(inverted_recording, alsa_file_pcm,
                                                         make_config, monkeypatch, tmp_path):
    _, _, truth = inverted_recording
    frames, rx, side = _run("yes", inverted_recording, alsa_file_pcm, make_config, monkeypatch,
                            tmp_path)
    assert rx.hello.inverted is True and rx.hello.polarity_certain
    assert len(frames) > 300 and all(f.flags == LOCKED | UNCALIBRATED for f in frames)  # raw, sure
    seq = np.array([f.seq for f in frames])
    vals = np.array([f.values for f in frames])
    common, ia, ib = np.intersect1d(seq, truth.seq, return_indices=True)
    keep = truth.good[ib]
    assert keep.sum() > 300
    assert np.abs(vals[ia][keep] - truth.values[ib][keep]).max() < 2e-3  # full scale
    fr = rx.raw_frames()
    assert fr.good.sum() == len(frames) and "uncertain" not in rx.stats().line()
    assert side[0]["polarity"][0] | {"stream_frame": 0} == {
        "stream_frame": 0, "inverted": True, "certain": True, "reversals": 0}


def test_auto_flags_every_frame_while_unsure(inverted_recording, alsa_file_pcm, make_config,
                                             monkeypatch, tmp_path):
    _, _, truth = inverted_recording
    frames, rx, side = _run("auto", inverted_recording, alsa_file_pcm, make_config, monkeypatch,
                            tmp_path)
    assert rx.hello.polarity_certain is False
    assert len(frames) > 300 and all(f.flags & POLARITY_UNCERTAIN for f in frames)
    fr = rx.raw_frames()  # as `mocap receive` writes them: none of them good
    assert len(fr) == len(frames) and not fr.good.any()
    assert f"; {len(frames)} frames of uncertain polarity, not used (set decode.inverted " \
        "on the device)" in rx.stats().line()
    notes = [p for d in side for p in d["polarity"]]
    assert notes and all(not p["certain"] for p in notes)


def test_a_reversal_is_announced_never_silent(make_config, caplog):
    """The decoder changes its mind: a hello at once with the new decision and the count,
    a warning, and a DecodeState for the sidecar."""
    from dataclasses import replace

    from processing.core.frames import Frames
    from processing.core.wire import FrameDecoder, Hello
    from recorderd.capture import Granted
    from recorderd.live import LiveDecoder

    class Sink:
        def __init__(self):
            self.wires = []

        def send_many(self, wires):
            self.wires += wires

        def close(self):
            pass
    states, sink = [], Sink()
    lv = LiveDecoder(make_config(decode={"enabled": True}), Granted("x", RATE, 2, "S16_LE", 1024, 4096),
                     outputs=sink, on_state=states.append)
    base = lv.decoder.status()
    seen = iter([replace(base, inverted=False, polarity_certain=False),
                 replace(base, inverted=True, polarity_certain=True)])
    for _ in range(2):
        st = next(seen)
        lv._follow_polarity(st)
        lv._emit(Frames.empty(), st)
    hellos = [m for w in sink.wires for m in FrameDecoder().feed_datagram(w) if isinstance(m, Hello)]
    assert [(h.inverted, h.polarity_certain, h.polarity_reversals) for h in hellos[-2:]] == \
        [(False, False, 0), (True, True, 1)]
    assert [s.polarity and (s.polarity["inverted"], s.polarity["reversals"]) for s in states] == \
        [None, (False, 0), (True, 1)]
    assert "polarity reversed" in caplog.text
