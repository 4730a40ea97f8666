"""Motion warping (thesis §5.4, eq. 22–25): bend captured limb directions through the
animator's pose constraints with smooth displacement curves (docs/WARPING.md).

Per bone and per channel k of its direction B (world frame, after heading) there are two
displacement curves, a scale s_k(t) (identity 1, eq. 22) and an offset o_k(t) (identity 0,
eq. 23). The warped direction is normalise(B∘s + o) (eq. 24 plus the normalisation the thesis
leaves implicit), so the chain (eq. 25, 16) keeps every bone length.

A constraint at t_c asks bone b to point along d. It adds one key per channel, on the scale or the
offset curve (its mode), with the value that makes B∘s + o equal d there exactly:
    scale:  s_k(t_c) = d_k / B_k(t_c)   (o_k(t_c) pinned to 0)
    offset: o_k(t_c) = d_k - B_k(t_c)   (s_k(t_c) pinned to 1)
The other curve of the channel gets an identity key at t_c when it has keys of its own there, so
every constraint is met exactly whatever the others and in any order. (Solving for s given the
interpolated o instead couples the two curves, and the system is singular e.g. for a scale and an
offset key on a still pose.) A scale key where |B_k| is tiny would be huge: that channel falls back
to offset and a warning says so.

Curves are cubic splines through their keys (scipy CubicSpline, clamped: zero slope at both ends of
each piece). A key with a radius r confines its influence to [t_c - r, t_c + r]: the piece ends there
at the identity, and one extra knot inside each end, whose value is solved, makes the curvature zero
too, so the curve joins the identity C2-smoothly. Overlapping intervals merge into one piece. Without
a radius a key acts over the whole take: the piece runs to the take's first/last frame, where the
value is solved for zero curvature (the curve levels off). One key alone: a constant displacement.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .errors import MocapError
from .skeleton import bone_starts, chain_positions

if TYPE_CHECKING:
    from scipy.interpolate import CubicSpline

MODES = ("offset", "scale")
# A scale key is d_k / B_k: below this |B_k| the factor would exceed 1/0.05 = 20 and amplify noise
# around it; the channel is warped by offset instead.
SCALE_MIN_CHANNEL = 0.05
# Where |B∘s + o| falls below this, the re-normalised direction swings fast: worth a warning.
MIN_WARPED_NORM = 0.1
# A bone's position constraint whose distance from the parent joint differs from the bone's length
# by more than this fraction cannot be reached exactly (the bone only points at it): warned.
POSITION_LENGTH_TOL = 0.01
_TIME_TOL_S = 1e-9
_TOML_KEYS = {"bone", "at", "dir", "pos", "mode", "radius"}


@dataclass(frozen=True)
class WarpConstraint:
    """At `at_s`, bone `bone` points along `direction` (world frame, after heading; any length)
    or its end joint is at `position` (world frame, metres; needs the chain)."""

    bone: str
    at_s: float
    direction: tuple[float, float, float] | None = None
    position: tuple[float, float, float] | None = None
    mode: str = "offset"  # which displacement curve takes the key: "offset" or "scale"
    radius_s: float | None = None  # influence confined to at_s ± radius_s; None: the whole take

    def __post_init__(self):
        if not isinstance(self.bone, str) or not self.bone:
            raise MocapError(f"warp constraint: 'bone' must be a bone name, got {self.bone!r}")
        if not _is_number(self.at_s):
            raise MocapError(f"warp constraint on {self.bone}: 'at' must be a time in seconds, got {self.at_s!r}")
        if (self.direction is None) == (self.position is None):
            raise MocapError(f"warp constraint on {self.bone}: give exactly one of 'dir' or 'pos'")
        for name, v in (("dir", self.direction), ("pos", self.position)):
            if v is not None and not _is_vector(v):
                raise MocapError(f"warp constraint on {self.bone}: '{name}' must be three numbers, got {v!r}")
        for name in ("direction", "position"):  # stored as plain float tuples, whatever was given
            if getattr(self, name) is not None:
                object.__setattr__(self, name, tuple(float(x) for x in getattr(self, name)))
        if self.direction is not None and math.hypot(*self.direction) < 1e-9:
            raise MocapError(f"warp constraint on {self.bone}: 'dir' must be a non-zero direction")
        if self.mode not in MODES:
            raise MocapError(f"warp constraint on {self.bone}: 'mode' must be 'offset' or 'scale', got {self.mode!r}")
        if self.radius_s is not None and not (_is_number(self.radius_s) and self.radius_s > 0):
            raise MocapError(f"warp constraint on {self.bone}: 'radius' must be a positive time in seconds, "
                             f"got {self.radius_s!r}")

    def to_dict(self) -> dict:
        """The `[[warp]]` table of edits.toml (inverse of parse_constraints)."""
        d = {"bone": self.bone, "at": float(self.at_s)}
        if self.direction is not None:
            d["dir"] = [float(x) for x in self.direction]
        else:
            d["pos"] = [float(x) for x in self.position]
        d["mode"] = self.mode
        if self.radius_s is not None:
            d["radius"] = float(self.radius_s)
        return d

    def describe(self) -> str:
        what = (f"dir ({', '.join(f'{x:g}' for x in self.direction)})" if self.direction is not None
                else f"pos ({', '.join(f'{x:g}' for x in self.position)}) m")
        radius = f", radius {self.radius_s:g} s" if self.radius_s is not None else ", whole take"
        return f"{self.bone} at {self.at_s:.3f} s: {what}, {self.mode}{radius}"


def _is_vector(v) -> bool:
    return isinstance(v, (list, tuple, np.ndarray)) and len(v) == 3 and all(_is_number(x) for x in v)


def _is_number(x) -> bool:
    return isinstance(x, (int, float, np.floating, np.integer)) and not isinstance(x, bool) and math.isfinite(x)


def parse_constraints(entries) -> list[WarpConstraint]:
    """The `[[warp]]` entries of a take's edits.toml (keys bone, at, dir or pos, mode, radius)."""
    if entries is None:
        return []
    if not isinstance(entries, list):
        raise MocapError(f"edits [[warp]] must be an array of tables, got {type(entries).__name__}")
    out = []
    for i, e in enumerate(entries, 1):
        if not isinstance(e, dict):
            raise MocapError(f"edits [[warp]] entry {i}: expected a table, got {e!r}")
        extra = sorted(set(e) - _TOML_KEYS)
        if extra:
            raise MocapError(f"edits [[warp]] entry {i}: unknown key {extra[0]!r} "
                             f"(expected {', '.join(sorted(_TOML_KEYS))})")
        for key in ("bone", "at"):
            if key not in e:
                raise MocapError(f"edits [[warp]] entry {i}: missing {key!r}")
        try:
            out.append(WarpConstraint(bone=e["bone"], at_s=e["at"], direction=e.get("dir"), position=e.get("pos"),
                                      mode=e.get("mode", "offset"), radius_s=e.get("radius")))
        except MocapError as err:
            detail = str(err).replace(f"warp constraint on {e['bone']}: ", "").replace("warp constraint: ", "")
            raise MocapError(f"edits [[warp]] entry {i} ({e['bone']}): {detail}") from None
    return out


# ---------------------------------------------------------------- displacement curves


@dataclass(frozen=True)
class Curve:
    """A displacement curve: `identity` outside its pieces; each piece (lo, hi, spline) holds the
    displacement from identity on [lo, hi] (±inf: a piece that runs to the take's end)."""

    identity: float
    pieces: tuple[tuple[float, float, CubicSpline], ...] = ()

    def __call__(self, t, nu: int = 0) -> np.ndarray:
        """Value (nu=0) or nu-th derivative at times t."""
        t = np.asarray(t, float)
        out = np.full(t.shape, self.identity if nu == 0 else 0.0)
        for lo, hi, spline in self.pieces:
            x0, x1 = spline.x[0], spline.x[-1]
            m = (t >= lo) & (t <= hi) if nu == 0 else (t >= x0) & (t <= x1)
            out[m] += spline(np.clip(t[m], x0, x1), nu)  # held beyond the take's ends
        return out

    def covers(self, t) -> np.ndarray:
        t = np.asarray(t, float)
        m = np.zeros(t.shape, bool)
        for lo, hi, _ in self.pieces:
            m |= (t >= lo) & (t <= hi)
        return m


def build_curve(identity: float, keys, pins, t_first: float, t_last: float) -> Curve:
    """The curve through `keys` [(t, displacement, radius or None)], with identity keys at the `pins`
    times that fall inside its pieces; the take spans [t_first, t_last]."""
    if not keys:
        return Curve(identity)
    spans = sorted(((t - r, t + r) if r is not None else (-math.inf, math.inf)) for t, _, r in keys)
    merged = [list(spans[0])]
    for lo, hi in spans[1:]:
        if lo <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], hi)
        else:
            merged.append([lo, hi])
    pieces = []
    for lo, hi in merged:
        inner = {t: v for t, v, _ in keys if lo <= t <= hi}
        inner.update({t: 0.0 for t in pins if lo < t < hi and t not in inner})
        pieces.append((lo, hi, _piece(sorted(inner.items()), lo, hi, t_first, t_last)))
    return Curve(identity, tuple(pieces))


def _piece(inner, lo, hi, t_first, t_last) -> CubicSpline:
    """Clamped spline through `inner` [(t, v)] whose ends meet the identity (finite lo/hi) or level
    off at the take's ends, with zero slope and zero curvature at both ends."""
    from scipy.interpolate import CubicSpline  # here: importing scipy.interpolate costs ~0.5 s
    t0, t1 = inner[0][0], inner[-1][0]
    left, right = [], []  # (t, value, solved): `solved` knots take the value giving zero end curvature
    if math.isfinite(lo):
        left = [(lo, 0.0, False), (0.5 * (lo + t0), 0.0, True)]
    elif t0 > t_first + _TIME_TOL_S:
        left = [(t_first, 0.0, True)]
    if math.isfinite(hi):
        right = [(0.5 * (t1 + hi), 0.0, True), (hi, 0.0, False)]
    elif t1 < t_last - _TIME_TOL_S:
        right = [(t_last, 0.0, True)]
    knots = left + [(t, val, False) for t, val in inner] + right
    x = np.array([k[0] for k in knots])
    v = np.array([k[1] for k in knots])
    if len(x) == 1:  # a one-frame take: a constant
        return CubicSpline([x[0], x[0] + 1.0], [v[0], v[0]], bc_type="clamped")
    solved = [i for i, k in enumerate(knots) if k[2]]
    if solved:
        ends = [x[0]] * any(k[2] for k in left) + [x[-1]] * any(k[2] for k in right)
        basis = CubicSpline(x, np.eye(len(x)), bc_type="clamped")  # curve(t) = basis(t) @ values
        rows = basis(np.array(ends), 2)  # curvature at each end, per knot value
        known = [i for i in range(len(x)) if i not in solved]
        v[solved] = np.linalg.solve(rows[:, solved], -rows[:, known] @ v[known])
    return CubicSpline(x, v, bc_type="clamped")


# ---------------------------------------------------------------- applying constraints


@dataclass(frozen=True)
class _Target:
    index: int  # 1-based position in the constraint list, for messages
    frame: int
    t: float
    d: np.ndarray  # unit target direction
    mode: str
    radius: float | None


def apply_warp(times, directions, bone_names, constraints, chain=None):
    """Warp `directions` (n, bones, 3; world frame after heading) at `times` (n,) so that every
    constraint holds at the frame nearest its time. `chain` (a processing.rig.Rig: bones with
    name/parent/length_m/offset_m and root_positions(times)) is needed for position constraints.
    Returns (warped directions, warnings). Frames no curve reaches are returned untouched."""
    out, _, warnings = _solve(times, directions, bone_names, constraints, chain)
    return out, warnings


def warp_curves(times, directions, bone_names, constraints, chain=None) -> dict[str, dict[tuple[str, int], Curve]]:
    """The displacement curves apply_warp uses, per constrained bone: {(mode, channel): Curve}."""
    return _solve(times, directions, bone_names, constraints, chain)[1]


def warp_function(times, directions, bone_names, constraints, chain=None):
    """The warp solved on one sampling of the motion, to apply to others: the curves are keyed at
    the frames of `times` nearest each constraint (there the constraints hold exactly, as with
    apply_warp), and the returned function (times', directions') -> directions' evaluates the
    same curves at any times (e.g. the capture's frames when `times` are the BVH's).
    Returns (function, warnings)."""
    _, curves, warnings = _solve(times, directions, bone_names, constraints, chain)
    names = list(bone_names)

    def warp(t, dirs):
        t = np.asarray(t, float)
        out = np.array(dirs, float)
        for name, bone_curves in curves.items():
            b = names.index(name)
            _check_directions(t, out[:, b], name)
            out[:, b] = _warped_bone(t, out[:, b], bone_curves, name, [])
        return out

    return warp, warnings


def _solve(times, directions, bone_names, constraints, chain):
    times = np.asarray(times, float)
    b_in = np.asarray(directions, float)
    names = list(bone_names)
    n = len(times)
    if times.ndim != 1 or n == 0 or not np.all(np.isfinite(times)) or (n > 1 and np.any(np.diff(times) <= 0)):
        raise MocapError("warp: times must be a non-empty, strictly increasing 1-D array of seconds")
    if b_in.shape != (n, len(names), 3):
        raise MocapError(f"warp: directions must have shape ({n}, {len(names)}, 3), got {b_in.shape}")
    out = b_in.copy()
    warnings: list[str] = []
    curves_by_bone: dict[str, dict] = {}
    if not constraints:
        return out, curves_by_bone, warnings
    by_bone = _check(times, names, constraints, chain)
    for b in _bone_order(names, chain):
        if b not in by_bone:
            continue
        _check_directions(times, b_in[:, b], names[b])
        targets = [_target(times, out, names, b, i, c, chain, warnings) for i, c in by_bone[b]]
        curves = curves_by_bone[names[b]] = _bone_curves(times, b_in[:, b], targets, names[b], warnings)
        out[:, b] = _warped_bone(times, b_in[:, b], curves, names[b], warnings)
    return out, curves_by_bone, warnings


def _check_directions(times, bone_dirs, bone) -> None:
    bad = ~np.all(np.isfinite(bone_dirs), axis=1) | (np.linalg.norm(bone_dirs, axis=1) < 1e-9)
    if bad.any():
        raise MocapError(f"warp: bone {bone} has no direction at {times[bad][0]:.3f} s "
                         f"({bad.sum()} frames), so its constraints cannot be applied")


def _warped_bone(times, bone_dirs, curves, bone, warnings) -> np.ndarray:
    """One bone's directions through its curves (eq. 24, normalised); frames that no curve
    reaches are returned as they were, bit for bit."""
    out = bone_dirs.copy()
    covered = np.zeros(len(times), bool)
    for c in curves.values():
        covered |= c.covers(times)
    if not covered.any():
        return out
    t = times[covered]
    s = np.stack([curves["scale", k](t) for k in range(3)], axis=1)
    o = np.stack([curves["offset", k](t) for k in range(3)], axis=1)
    vec = bone_dirs[covered] * s + o  # eq. 24, channel by channel
    norm = np.linalg.norm(vec, axis=1)
    if norm.min() < MIN_WARPED_NORM:
        k = int(np.argmin(norm))
        warnings.append(f"bone {bone}: the warped direction nearly vanishes at {t[k]:.3f} s "
                        f"(|B·s+o| = {norm[k]:.3f}), so it turns fast there; "
                        "add a key in between or give the constraints a radius")
    vanished = norm < 1e-12  # B∘s + o exactly zero: no direction at all; keep the captured one
    out[covered] = np.where(vanished[:, None], bone_dirs[covered], vec / np.where(vanished, 1.0, norm)[:, None])
    return out


def _check(times, names, constraints, chain) -> dict[int, list]:
    """Validate against the take; constraints grouped by bone index, keeping their order."""
    t_first, t_last = times[0], times[-1]
    frame_s = float(np.median(np.diff(times))) if len(times) > 1 else 0.0
    by_bone: dict[int, list] = {}
    seen: dict[tuple[int, int], int] = {}
    for i, c in enumerate(constraints, 1):
        where = f"warp constraint {i} ({c.describe()})"
        if c.bone not in names:
            raise MocapError(f"{where}: no bone {c.bone!r} (bones: {', '.join(names)})")
        if not (t_first - _TIME_TOL_S <= c.at_s <= t_last + _TIME_TOL_S):
            raise MocapError(f"{where}: time {c.at_s:.3f} s is outside the take ({t_first:.3f}–{t_last:.3f} s)")
        if c.radius_s is not None and c.radius_s < frame_s:
            raise MocapError(f"{where}: radius {c.radius_s:g} s is shorter than a frame ({frame_s:.4f} s)")
        if c.position is not None and chain is None:
            raise MocapError(f"{where}: a position constraint needs the rig's chain")
        b = names.index(c.bone)
        frame = int(np.argmin(np.abs(times - c.at_s)))
        if (b, frame) in seen:
            raise MocapError(f"{where}: constraint {seen[b, frame]} already acts on bone {c.bone} at frame "
                             f"{frame} ({times[frame]:.3f} s); keep one of them")
        seen[b, frame] = i
        by_bone.setdefault(b, []).append((i, c))
    return by_bone


def _bone_order(names, chain) -> list[int]:
    """Parents before children, so a position constraint sees its parent joint already warped."""
    if chain is None:
        return list(range(len(names)))
    rank = {b.name: k for k, b in enumerate(chain.bones)}  # a rig lists parents before children
    return sorted(range(len(names)), key=lambda b: rank.get(names[b], len(rank) + b))


def _target(times, warped, names, b, index, c, chain, warnings) -> _Target:
    frame = int(np.argmin(np.abs(times - c.at_s)))
    if c.direction is not None:
        d = np.asarray(c.direction, float)
    else:
        start, length = _joint_start(times[frame], warped[frame], names, names[b], chain)
        d = np.asarray(c.position, float) - start
        dist = float(np.linalg.norm(d))
        if dist < 1e-9:
            raise MocapError(f"warp constraint {index} ({c.describe()}): the position is the bone's own start joint")
        if abs(dist - length) > POSITION_LENGTH_TOL * length:
            warnings.append(f"warp constraint {index} ({c.describe()}): the position is {dist:.3f} m from the "
                            f"bone's start but the bone is {length:.3f} m long: it points at it, its end "
                            f"{1000 * abs(dist - length):.1f} mm {'short of' if dist > length else 'beyond'} it")
    return _Target(index, frame, float(times[frame]), d / np.linalg.norm(d), c.mode, c.radius_s)


def _joint_start(t, frame_dirs, names, bone, chain) -> tuple[np.ndarray, float]:
    """Start joint of `bone` at time t through the chain (eq. 16) and the bone's length."""
    rig_names = [bb.name for bb in chain.bones]
    if bone not in rig_names:
        raise MocapError(f"warp: the rig has no bone {bone!r}")
    dirs = np.array([frame_dirs[names.index(n)] if n in names else np.full(3, np.nan) for n in rig_names])
    root = np.asarray(chain.root_positions(np.array([t])), float)
    k = rig_names.index(bone)
    start = bone_starts(chain, chain_positions(chain, dirs[None], root))[0, k]
    if not np.all(np.isfinite(start)):
        raise MocapError(f"warp: bone {bone!r} hangs from a rig bone that has no direction in the take")
    return start, float(chain.bones[k].length_m)


def _bone_curves(times, bone_dirs, targets, bone, warnings) -> dict[tuple[str, int], Curve]:
    """The six curves of one bone: {("scale"|"offset", channel): Curve}."""
    t_first, t_last = float(times[0]), float(times[-1])
    curves = {}
    for k in range(3):
        keys = {"scale": [], "offset": []}
        for tg in targets:
            bk, dk = bone_dirs[tg.frame, k], tg.d[k]
            mode = tg.mode
            if mode == "scale" and abs(bk) < SCALE_MIN_CHANNEL:
                mode = "offset"
                warnings.append(f"warp constraint {tg.index} (bone {bone} at {tg.t:.3f} s): channel "
                                f"{'xyz'[k]} of the direction is {bk:+.3f}, too near zero to scale; "
                                "offset used for that channel")
            keys[mode].append((tg.t, dk / bk - 1.0 if mode == "scale" else dk - bk, tg.radius))
        for mode, identity in (("scale", 1.0), ("offset", 0.0)):
            other = keys["offset" if mode == "scale" else "scale"]
            curves[mode, k] = build_curve(identity, keys[mode], [t for t, _, _ in other], t_first, t_last)
    return curves
