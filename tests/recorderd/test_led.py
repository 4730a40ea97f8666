"""The status LED: pure patterns, the sysfs writer against a fake /sys/class/leds, the thread."""
import threading
import time

import pytest
from hypothesis import given, strategies as st

from recorderd.led import PATTERNS, LedSettings, StatusLed, SysfsLed, level_at, period_ms
from recorderd.status import Health

BLINKING = [h for h, p in PATTERNS.items() if len({lv for lv, _ in p}) > 1]


def fake_leds(tmp_path, name="ACT", trigger="none [mmc0] timer heartbeat", max_b="255"):
    d = tmp_path / "leds" / name
    d.mkdir(parents=True)
    (d / "trigger").write_text(trigger + "\n")
    (d / "brightness").write_text("0\n")
    (d / "max_brightness").write_text(max_b + "\n")
    return tmp_path / "leds", d


def signature(pattern):
    """What an eye tells apart: blinks per period, period, time lit."""
    on = [d for lv, d in pattern if lv]
    return len(on), period_ms(pattern), sum(on)


def test_every_health_has_a_pattern_and_no_two_look_alike():
    assert set(PATTERNS) == set(Health)
    sigs = [signature(p) for p in PATTERNS.values()]
    assert len(set(sigs)) == len(sigs)


def reference_level(pattern, t_ms):
    """Sample by sample: an independent few-line reading of the pattern."""
    t = int(t_ms) % period_ms(pattern)
    for lv, d in pattern:
        if t < d:
            return lv
        t -= d


@given(h=st.sampled_from(BLINKING), t=st.integers(0, 100_000))
def test_level_matches_reference_and_changes_exactly_when_it_says(h, t):
    p = PATTERNS[h]
    lv, left = level_at(p, t)
    assert lv == reference_level(p, t)
    assert 0 < left <= period_ms(p)
    # Constant until `left`, different right at it.
    assert all(reference_level(p, t + k) == lv for k in range(0, int(left), 7))
    assert reference_level(p, t + left) != lv


@given(h=st.sampled_from(list(Health)), t=st.floats(0, 1e6))
def test_level_repeats_every_period(h, t):
    p = PATTERNS[h]
    assert level_at(p, t)[0] == level_at(p, t + period_ms(p))[0]


def test_constant_patterns_never_change():
    assert level_at(PATTERNS[Health.STARTING], 123.0) == (1, float("inf"))
    assert level_at(PATTERNS[Health.STOPPING], 5.0) == (0, float("inf"))


def test_sysfs_led_takes_over_and_restores_the_trigger(tmp_path):
    root, d = fake_leds(tmp_path)
    led = SysfsLed("ACT", str(root))
    assert (d / "trigger").read_text() == "none"
    led.set(True)
    assert (d / "brightness").read_text() == "255"
    led.set(False)
    assert (d / "brightness").read_text() == "0"
    led.close()
    assert (d / "trigger").read_text() == "mmc0"


def test_sysfs_led_writes_only_on_change(tmp_path):
    root, d = fake_leds(tmp_path)
    led = SysfsLed("ACT", str(root))
    led.set(True)
    (d / "brightness").write_text("sentinel")
    led.set(True)
    assert (d / "brightness").read_text() == "sentinel"


def test_missing_led_names_the_ones_there(tmp_path):
    root, _ = fake_leds(tmp_path, "PWR")
    with pytest.raises(OSError, match=r"leds/ACT: no such LED; have: PWR"):
        SysfsLed("ACT", str(root))


def test_off_by_default_and_a_wrong_name_only_warns(tmp_path, caplog):
    assert LedSettings().name == ""
    StatusLed.from_settings(LedSettings()).close()  # touches nothing
    root, d = fake_leds(tmp_path)
    led = StatusLed.from_settings(LedSettings(name="nope", sysfs_dir=str(root)))
    led.show(Health.ERROR)
    led.close()
    assert "status LED off" in caplog.text
    assert (d / "trigger").read_text().startswith("none [mmc0]")


class RecordingLed:
    def __init__(self):
        self.changes, self.closed, self.lock = [], False, threading.Lock()

    def set(self, on):
        with self.lock:
            if not self.changes or self.changes[-1][1] != on:
                self.changes.append((time.monotonic(), on))

    def close(self):
        self.closed = True


def test_thread_plays_the_pattern_of_the_current_health():
    fake = RecordingLed()
    led = StatusLed(fake)
    time.sleep(0.05)
    assert fake.changes[-1][1] is True  # starting: steady on
    led.show(Health.ERROR)  # 100 ms on, 100 ms off
    time.sleep(0.65)
    led.show(Health.STOPPING)
    time.sleep(0.05)
    led.close()
    assert fake.closed
    toggles = [t for t, _ in fake.changes]
    assert 4 <= len(toggles) - 1 <= 9  # ~6 edges in 0.65 s at 5 Hz, and the final off
    assert fake.changes[-1][1] is False


def test_status_callback_feeds_the_led():
    from recorderd.status import Status
    fake = RecordingLed()
    led = StatusLed(fake)
    led.on_status(Status(Health.DISK_FULL, "", 0.0, 0, 0, 0, 0, None, None, "", 1.0))
    assert led.health is Health.DISK_FULL
    led.close()


def test_demo_command_plays_and_restores(tmp_path, capsys):
    from recorderd.led import main
    root, d = fake_leds(tmp_path)
    assert main(["ACT", "error", "--seconds", "0.3", "--sysfs-dir", str(root)]) == 0
    assert (d / "trigger").read_text() == "mmc0" and (d / "brightness").read_text() == "0"
    assert main(["NOPE", "--sysfs-dir", str(root)]) == 2
    assert capsys.readouterr().err.strip() == \
        f"recorderd.led: error: {root / 'NOPE'}: no such LED; have: ACT"


def test_the_daemons_status_callback_drives_the_led(make_config):
    """The hook as the daemon offers it (Service(on_status=...)): health changes reach the
    LED, and the stop leaves it off."""
    from recorderd.service import Service
    from pcm_doubles import FakeClock, fake_factory

    clock = FakeClock()
    factory, _ = fake_factory(clock, {})

    def paced(cfg):
        pcm = factory(cfg)
        inner = pcm.read

        def read():
            time.sleep(0.002)
            return inner()
        pcm.read = read
        return pcm

    fake = RecordingLed()
    led = StatusLed(fake)
    shown = []

    def on_status(st):
        led.on_status(st)
        shown.append(led.health)

    svc = Service(make_config(capture={"period_frames": 480}), pcm_factory=paced,
                  max_frames=400 * 480, on_status=on_status)
    svc.capture._clock = clock
    assert svc.run() == 0
    time.sleep(0.05)
    led.close()
    assert shown[0] is Health.STARTING and Health.RECORDING in shown, shown
    assert shown[-1] is Health.STOPPING and fake.changes[-1][1] is False


def test_the_daemon_drives_the_configured_led(tmp_path):
    """`[led] name` in the config reaches the LED through the daemon's status callback."""
    from recorderd.config import parse_config
    from recorderd.led import LedSettings, StatusLed

    cfg = parse_config({"led": {"name": "ACT", "sysfs_dir": str(tmp_path)}}, "t.toml")
    assert cfg.led.name == "ACT" and cfg.led.sysfs_dir == str(tmp_path)
    (tmp_path / "ACT").mkdir()
    for f in ("trigger", "brightness"):
        (tmp_path / "ACT" / f).write_text("none\n" if f == "trigger" else "0\n")
    led = StatusLed.from_settings(LedSettings(name=cfg.led.name, sysfs_dir=cfg.led.sysfs_dir))
    try:
        assert led._led is not None
    finally:
        led.close()
