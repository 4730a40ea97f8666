"""Configuration: one-line errors naming key, value and what is allowed; --check-config;
the docs and the commented default file list every key."""
from __future__ import annotations

import re
import subprocess
import sys
import tomllib

import pytest

from recorderd.capture import device_absent
from recorderd.cli import main
from recorderd.config import Config, keys, load_config, parse_config
from recorderd.errors import ConfigError
from recorderd_helpers import REPO


@pytest.mark.parametrize("doc,msg", [
    ({"decode": {"inverted": "maybe"}}, 'decode.inverted = "maybe": expected one of auto, yes, no'),
    ({"decode": {"inverted": True}}, "decode.inverted = true: expected one of auto, yes, no"),
    ({"decode": {"sync_channel": 1}}, "decode.sync_channel = 1: expected one of auto, left, right"),
    ({"capture": {"rate_hz": 12345}},
     "capture.rate_hz = 12345: expected one of 44100, 48000, 88200, 96000"),
    ({"capture": {"format": "S8"}},
     'capture.format = "S8": expected one of S16_LE, S24_3LE, S32_LE, FLOAT_LE'),
    ({"capture": {"period_frames": 10}}, "capture.period_frames = 10: expected an integer in 32..65536"),
    ({"capture": {"channels": 1}}, "capture.channels = 1: expected 2 (left = multiplexer, right = sync)"),
    ({"segments": {"sync_interval_s": "2"}},
     'segments.sync_interval_s = "2": expected a number in 0.01..60'),
    ({"segments": {"purge_offloaded": 1}}, "segments.purge_offloaded = 1: expected true or false"),
    ({"output": {"udp": ["localhost"]}},
     'output.udp = [\'localhost\']: expected a list of "host:port" strings'),
    ({"capture": {"rate": 48000}}, "unknown key capture.rate; [capture] takes device, rate_hz"),
    ({"captur": {}}, "unknown table [captur]; expected one of [capture]"),
    ({"decode": {"enabled": True, "range_calibration": "/nonexistent.json"}},
     'decode.range_calibration = "/nonexistent.json": no such file'),
])
def test_bad_values_are_one_line(doc, msg):
    with pytest.raises(ConfigError) as e:
        parse_config(doc, "r.toml")
    text = str(e.value)
    assert "\n" not in text and text.startswith("r.toml: ") and msg in text


def test_defaults_and_values():
    cfg = parse_config({"capture": {"device": "hw:1,0", "rate_hz": 96000},
                        "output": {"udp": ["127.0.0.1:9000", "[::1]:9001"]}})
    assert cfg.capture.device == "hw:1,0" and cfg.capture.rate_hz == 96000
    assert cfg.capture.period_frames == 4096 and cfg.segments.sync_interval_s == 2.0
    assert cfg.output.udp == ("127.0.0.1:9000", "[::1]:9001")
    assert parse_config({}) == Config(path="<config>")


def test_check_config_cli(tmp_path, capsys):
    good = tmp_path / "good.toml"
    good.write_text('[capture]\ndevice = "hw:1"\n')
    assert main(["--check-config", "--config", str(good)]) == 0
    assert "ok" in capsys.readouterr().out
    bad = tmp_path / "bad.toml"
    bad.write_text('[segments]\nmax_duration_s = -1\n')
    assert main(["--check-config", "--config", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err == f"recorderd: error: {bad}: segments.max_duration_s = -1: expected a number in 0.001..86400\n"
    assert main(["--config", str(tmp_path / "none.toml")]) == 2
    assert "no such config file" in capsys.readouterr().err
    (tmp_path / "broken.toml").write_text("[capture\n")
    assert main(["--check-config", "--config", str(tmp_path / "broken.toml")]) == 2
    assert "not valid TOML" in capsys.readouterr().err


def test_default_file_is_valid_and_lists_every_key_commented():
    path = REPO / "systemd" / "recorderd.toml"
    text = path.read_text()
    assert load_config(path) == Config(path=str(path))  # all commented: the defaults
    uncommented = {}
    table = None
    for line in text.splitlines():
        m = re.match(r"#\s*\[(\w+)\]", line)
        if m:
            table = m.group(1)
        m = re.match(r"#\s*(\w+)\s*=\s*(.*)", line)
        if m and table:
            uncommented[f"{table}.{m.group(1)}"] = m.group(2)
    assert set(uncommented) == set(keys())
    # the commented values are the defaults
    doc = {}
    for k, v in uncommented.items():
        t, name = k.split(".")
        doc.setdefault(t, {})[name] = tomllib.loads(f"x = {v}")["x"]
    assert parse_config(doc, str(path)) == Config(path=str(path))


def test_docs_describe_every_key():
    doc = (REPO / "docs" / "RECORDERD.md").read_text()
    missing = [k for k in keys() if f"`{k}`" not in doc]
    assert not missing


def test_importing_the_daemon_is_light():
    """Recording alone loads none of the heavy modules (the wire format's module is light too)."""
    code = ("import sys, recorderd.cli, recorderd.service, recorderd.config, recorderd.sinks, "
            "recorderd.capture, recorderd.segments, recorderd.control, recorderd.led, "
            "processing.core.wire; "
            "heavy = [m for m in ('numpy', 'scipy', 'matplotlib', 'alsaaudio', 'serial') "
            "if m in sys.modules]; print(heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


@pytest.mark.parametrize("device, why", [
    ("hw:1,0", None), ("hw:1", None), ("plughw:CARD=Device,DEV=0", None), ("sysdefault:1", None),
    ("default", None), ("fifo", None), ("dsnoop:CARD=PCH", None),
    ("hw:5,0", "no sound card 5 (cards present: 0 PCH, 1 Device)"),
    ("plughw:CARD=Other,DEV=0", "no sound card Other (cards present: 0 PCH, 1 Device)"),
    ("hw:1,2", "card 1 (Device) has no capture device 2"),
    ("plughw:CARD=Device,DEV=3", "card 1 (Device) has no capture device 3"),
])
def test_absent_device_is_named(device, why):
    cards = {0: "PCH", 1: "Device"}
    assert device_absent(device, cards, lambda card, dev: dev == 0) == why


def test_no_card_at_all_for_default():
    assert device_absent("default", {}, lambda c, d: None) == "no sound card is present"
    assert device_absent("fifo", {}, lambda c, d: None) is None  # a PCM the ALSA config defines


def test_check_config_says_when_the_card_is_absent(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("recorderd.capture._cards", lambda: {0: "PCH"})
    p = tmp_path / "c.toml"
    p.write_text('[capture]\ndevice = "hw:3,0"\n')
    assert main(["--check-config", "--config", str(p)]) == 0  # valid: the daemon waits for it
    out = capsys.readouterr().out
    assert out.startswith(f"{p}: ok: hw:3,0 48000 Hz") and out.endswith(
        '; but capture device "hw:3,0" is absent now (no sound card 3 (cards present: 0 PCH)): '
        "recorderd starts and waits for it\n")
    p.write_text('[capture]\ndevice = "hw:0,0"\n')
    monkeypatch.setattr("recorderd.capture._has_capture_pcm", lambda c, d: True)
    assert main(["--check-config", "--config", str(p)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"{p}: ok: hw:0,0 48000 Hz") and "absent" not in out


def test_polarity_keys_reach_the_decoder(make_config):
    d = make_config(decode={"inverted": "yes", "sync_channel": "right"}).decode
    assert d.decoder_polarity() == {"inverted": True, "sync_channel": 1}
    assert make_config().decode.decoder_polarity() == {"inverted": None, "sync_channel": None}
    assert make_config(decode={"inverted": "no", "sync_channel": "left"}).decode.decoder_polarity() \
        == {"inverted": False, "sync_channel": 0}


def test_check_config_names_a_bad_polarity_key(tmp_path, capsys):
    p = tmp_path / "c.toml"
    p.write_text('[decode]\ninverted = "inverse"\n')
    assert main(["--check-config", "--config", str(p)]) == 2
    assert capsys.readouterr().err == (f'recorderd: error: {p}: decode.inverted = "inverse": '
                                       "expected one of auto, yes, no\n")
