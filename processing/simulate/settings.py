"""Render settings of a line-in recording (SIGNAL.md): one frozen dataclass, units in the names.

Defaults are the nominal case: a 60 Hz board into a 48 kHz 16-bit sound card with a
10 Hz AC-coupling corner on both channels, a little hiss, no faults.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

from ..errors import MocapError

FORMATS = ("int16", "int24", "float32")
GAP_MODES = ("silence", "drop")


def _pair(value, name: str) -> tuple:
    if value is None or isinstance(value, (int, float)):
        return (value, value)
    try:
        a, b = value
    except (TypeError, ValueError):
        raise MocapError(f"{name} must be one number, None, or a (left, right) pair; got {value!r}") from None
    return (a, b)


@dataclass(frozen=True)
class LineInSettings:
    # --- the recording -----------------------------------------------------
    fs: int = 48000  # sample rate, Hz (SIGNAL.md: 44100, 48000, 88200, 96000)
    fmt: str = "int16"  # WAV sample format: "int16" | "int24" | "float32"
    duration_s: float = 10.0  # length before any dropped samples
    seed: int = 0  # every random draw below (board noise, glitches, jitter, hiss...)
    # --- the RC (555) timer that steps the multiplexer ---------------------
    cycle_hz: float = 60.0  # cycle rate at t = 0 (SIGNAL.md: 50-70 Hz)
    drift_per_s: float = 0.0005  # linear rate drift, fraction of cycle_hz per second (<= 0.005)
    wobble: float = 0.01  # slow sinusoidal rate wobble, fractional amplitude
    wobble_period_s: float = 7.0  # period of that wobble
    jitter: float = 0.0005  # per-slot period jitter, fractional std (clipped at 3 std)
    start_phase: float = 0.0  # fraction of a cycle already elapsed at the first sample
    # --- the multiplexer output (left channel before the recorder) --------
    sample_at: str = "slot"  # "slot": each input read in its own slot; "cycle": all at the cycle's start
    settle_fraction: float = 0.15  # switching transient decays to 1e-6 within this fraction of a slot
    glitch_prob: float = 0.03  # chance that a slot carries a switching glitch
    glitch_v: float = 0.3  # glitch amplitude, volts (uniform in +-glitch_v), inside the first 25 %
    board_noise_v: float = 0.0005  # white noise on the multiplexer output, volts rms
    sync_fs: float = 0.25  # MSB (right channel) amplitude as recorded, full scale: +-sync_fs
    # --- the recorder -------------------------------------------------------
    hp_corner_hz: tuple = (10.0, 10.0)  # first-order AC-coupling corner per channel (left, right); None = DC
    adc_oversample: int = 4  # the analog signal is rendered this much faster, then band-limited down
    gain_fs_per_v: float = 0.4  # recorder gain: WAV full scale per volt of multiplexer output
    invert: bool = False  # both channels inverted
    swap: bool = False  # sync on the left, staircase on the right
    dc_offset_fs: tuple = (0.0, 0.0)  # added after the coupling, full scale (left, right)
    hiss_fs: float = 1e-4  # white noise, full scale rms
    hum_fs: float = 0.0  # mains hum amplitude, full scale (both channels, a third harmonic at 30 %)
    hum_hz: float = 50.0  # 50 or 60
    clip_fs: float = 1.0  # the ADC saturates here (lower it, or raise the gain, to clip)
    gaps: tuple = ()  # recorder overruns: ((start_s, duration_s, "silence" | "drop"), ...)
    sync_loss: tuple = ()  # sync channel missing (loose jack): ((start_s, duration_s), ...)

    def __post_init__(self) -> None:
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 (frozen)
        set_("hp_corner_hz", _pair(self.hp_corner_hz, "hp_corner_hz"))
        set_("dc_offset_fs", tuple(float(v) for v in _pair(self.dc_offset_fs, "dc_offset_fs")))
        try:
            set_("gaps", tuple((float(t), float(d), str(m)) for t, d, m in self.gaps))
        except (TypeError, ValueError):
            raise MocapError(f"gaps must be (start_s, duration_s, 'silence'|'drop') triples, got {self.gaps!r}") from None
        try:
            set_("sync_loss", tuple((float(t), float(d)) for t, d in self.sync_loss))
        except (TypeError, ValueError):
            raise MocapError(f"sync_loss must be (start_s, duration_s) pairs, got {self.sync_loss!r}") from None
        self._validate()

    def _validate(self) -> None:
        def need(ok: bool, what: str) -> None:
            if not ok:
                raise MocapError(what)
        need(isinstance(self.fs, int) and 8000 <= self.fs <= 384000, f"fs must be a whole number of Hz in 8000..384000, got {self.fs!r}")
        need(self.fmt in FORMATS, f"fmt must be one of {', '.join(FORMATS)}, got {self.fmt!r}")
        need(self.sample_at in ("slot", "cycle"), f"sample_at must be 'slot' or 'cycle', got {self.sample_at!r}")
        need(self.duration_s > 0, f"duration_s must be > 0, got {self.duration_s}")
        need(20 <= self.cycle_hz <= 200, f"cycle_hz must be in 20..200 Hz (SIGNAL.md: 50-70), got {self.cycle_hz}")
        need(0 <= self.wobble < 0.2 and abs(self.drift_per_s) < 0.05 and 0 <= self.jitter < 0.02,
             "wobble, drift_per_s and jitter are fractions: wobble < 0.2, |drift_per_s| < 0.05, jitter < 0.02")
        need(self.wobble_period_s > 0, f"wobble_period_s must be > 0, got {self.wobble_period_s}")
        need(0 <= self.start_phase < 1, f"start_phase must be in [0, 1), got {self.start_phase}")
        need(0 < self.settle_fraction <= 0.25, f"settle_fraction must be in (0, 0.25], got {self.settle_fraction}")
        need(0 <= self.glitch_prob <= 1, f"glitch_prob must be in [0, 1], got {self.glitch_prob}")
        for fc in self.hp_corner_hz:
            need(fc is None or 0 < fc < self.fs / 4, f"hp_corner_hz must be None or in (0, fs/4) Hz, got {fc!r}")
        need(isinstance(self.adc_oversample, int) and 1 <= self.adc_oversample <= 16,
             f"adc_oversample must be a whole number in 1..16, got {self.adc_oversample!r}")
        need(self.gain_fs_per_v > 0 and self.clip_fs > 0, "gain_fs_per_v and clip_fs must be > 0")
        need(self.hum_hz > 0, f"hum_hz must be > 0, got {self.hum_hz}")
        for t, d, mode in self.gaps:
            need(mode in GAP_MODES, f"gap mode must be 'silence' or 'drop', got {mode!r}")
            need(t >= 0 and d > 0, f"a gap needs start_s >= 0 and duration_s > 0, got ({t}, {d})")
        for t, d in self.sync_loss:
            need(t >= 0 and d > 0, f"a sync loss needs start_s >= 0 and duration_s > 0, got ({t}, {d})")

    def to_dict(self) -> dict:
        return asdict(self)
