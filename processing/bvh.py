"""BVH motion files: read, write, forward kinematics.

Conventions (checked against bvhio on the files in ../shared/data/bvh, see
tests/processing/test_bvh.py):
- Rotation channels are Euler angles in degrees, intrinsic, applied in the
  order the CHANNELS line lists them: R = R_first · R_second · R_third. Every
  joint may have its own order (CMU files mix ZXY and ZYX).
- A joint's local translation is its OFFSET; position channels on a non-root
  joint REPLACE the matching OFFSET component (Bandai files carry the full
  local translation in them).
- The root: by default its position channels are the root translation and
  replace its OFFSET too (the common convention: Blender, bvhio). Some
  exporters write the root's OFFSET as the rest height and the channels as a
  displacement from it (cmuiclone_006_05: OFFSET (0, 105.2, 0), channels a few
  cm); `read_bvh(path, root_position="add")` adds the two. The default puts
  that file's skeleton about 1 m too low, which changes no velocity or
  acceleration.
- Units and axes are the file's (cm and Y-up for most); `bvh_to_world`
  converts to the project's world frame.

Quaternions crossing this module's boundary are scalar-LAST (x, y, z, w),
scipy's order.
"""
from __future__ import annotations

import os
import warnings
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy.spatial.transform import Rotation

from .core.rotations import euler_quat, quat_multiply
from .errors import InputError, MocapError, open_input

ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")
POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
ROOT_POSITION_MODES = ("replace", "add")
_NUMBER = "%.10g"  # channel values and offsets: 10 significant digits, ~1e-9 relative
_BLOCK_ROWS = 4096  # frames formatted per operation: as fast as all at once, memory bounded


@dataclass
class Joint:
    name: str
    parent: int  # index into Motion.joints, -1 for the root
    offset: np.ndarray  # (3,) rest translation from the parent, file units
    channels: tuple[str, ...]  # e.g. ("Xposition", ..., "Zrotation", "Xrotation", "Yrotation")
    end_site: np.ndarray | None = None  # (3,) End Site offset in this joint's frame, if any

    @property
    def rotation_order(self) -> str:
        """Axes of the rotation channels in CHANNELS order, e.g. 'ZXY' ('' if none)."""
        return "".join(c[0] for c in self.channels if c in ROTATION_CHANNELS)


@dataclass
class Motion:
    """A skeleton and its frames. Forward kinematics is cached: treat a Motion as immutable
    (build a new one rather than editing `frames` in place)."""

    joints: list[Joint]
    frame_time: float  # seconds per frame
    frames: np.ndarray  # (n_frames, n_channels), channel values in file order
    root_position: str = "replace"  # "replace" | "add": see the module docstring
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        self.frames = np.asarray(self.frames, float)
        if self.frames.ndim != 2 or self.frames.shape[1] != sum(len(j.channels) for j in self.joints):
            raise MocapError(f"BVH motion: frames must be (n, {sum(len(j.channels) for j in self.joints)}), "
                             f"got {self.frames.shape}")
        if self.root_position not in ROOT_POSITION_MODES:
            raise MocapError(f"root_position must be one of {ROOT_POSITION_MODES}, not {self.root_position!r}")

    # --- naming -----------------------------------------------------------
    @property
    def names(self) -> list[str]:
        return [j.name for j in self.joints]

    def index(self, name: str) -> int:
        for i, j in enumerate(self.joints):
            if j.name == name:
                return i
        few = ", ".join(self.names[:8]) + (", ..." if len(self.joints) > 8 else "")
        raise MocapError(f"no joint named {name!r} in the BVH skeleton (joints: {few})")

    def children(self, i: int) -> list[int]:
        return [k for k, j in enumerate(self.joints) if j.parent == i]

    # --- timing -----------------------------------------------------------
    @property
    def n_frames(self) -> int:
        return self.frames.shape[0]

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    @property
    def times(self) -> np.ndarray:
        return np.arange(self.n_frames) * self.frame_time

    @property
    def duration_s(self) -> float:
        return (self.n_frames - 1) * self.frame_time

    # --- channels ---------------------------------------------------------
    @cached_property
    def _columns(self) -> list[slice]:
        out, k = [], 0
        for j in self.joints:
            out.append(slice(k, k + len(j.channels)))
            k += len(j.channels)
        return out

    def channel(self, joint: int, name: str) -> np.ndarray | None:
        """One channel's values over all frames, or None if the joint lacks it."""
        j = self.joints[joint]
        if name not in j.channels:
            return None
        return self.frames[:, self._columns[joint].start + j.channels.index(name)]

    def local_translations(self, joints: list[int] | None = None) -> np.ndarray:
        """(n_frames, n_joints, 3) each joint's translation in its parent's frame (of `joints` only
        when given, in that order)."""
        joints = range(len(self.joints)) if joints is None else joints
        out = np.empty((self.n_frames, len(joints), 3))
        for k, i in enumerate(joints):
            j = self.joints[i]
            out[:, k] = j.offset
            for axis, name in enumerate(POSITION_CHANNELS):
                v = self.channel(i, name)
                if v is not None:
                    out[:, k, axis] = v + (j.offset[axis] if j.parent < 0 and self.root_position == "add" else 0)
        return out

    def local_rotations(self, joints: list[int] | None = None) -> np.ndarray:
        """(n_frames, n_joints, 4) each joint's rotation relative to its parent, scalar-last quaternions
        (of `joints` only when given, in that order)."""
        joints = range(len(self.joints)) if joints is None else joints
        out = np.empty((self.n_frames, len(joints), 4))
        out[...] = (0.0, 0.0, 0.0, 1.0)
        for k, i in enumerate(joints):
            order = self.joints[i].rotation_order
            if order:
                angles = np.stack([self.channel(i, f"{a}rotation") for a in order], axis=1)
                # Intrinsic: R = R_first · R_second · R_third.
                out[:, k] = euler_quat(order, np.radians(angles))
        return out

    # --- forward kinematics ----------------------------------------------
    def world_transforms(self) -> tuple[np.ndarray, np.ndarray]:
        """World positions (n_frames, n_joints, 3) and rotations (n_frames, n_joints, 4, scalar-last)."""
        if "world" not in self._cache:
            self._cache["world"] = self._forward(list(range(len(self.joints))))
        pos, quats = self._cache["world"]
        return pos.copy(), quats.copy()

    def world_position(self, joint: int) -> np.ndarray:
        """(n_frames, 3) one joint's world position, from the joints of its chain only (a hand's
        chain is a few of a skeleton's joints); the same numbers as world_transforms'."""
        if "world" in self._cache:
            return self._cache["world"][0][:, joint].copy()
        chain = [joint]
        while self.joints[chain[-1]].parent >= 0:
            chain.append(self.joints[chain[-1]].parent)
        return self._forward(chain[::-1])[0][:, -1]

    def _forward(self, joints: list[int]) -> tuple[np.ndarray, np.ndarray]:
        """Forward kinematics of `joints` (each joint's parent listed before it)."""
        t = self.local_translations(joints)
        q = self.local_rotations(joints)
        at = {i: k for k, i in enumerate(joints)}
        pos = np.empty_like(t)
        quats = np.empty_like(q)
        for k, i in enumerate(joints):
            parent = self.joints[i].parent
            if parent < 0:
                pos[:, k] = t[:, k]
                quats[:, k] = q[:, k]
            else:
                pq = quats[:, at[parent]]
                pos[:, k] = pos[:, at[parent]] + Rotation.from_quat(pq).apply(t[:, k])
                quats[:, k] = quat_multiply(pq, q[:, k])
        quats /= np.linalg.norm(quats, axis=-1, keepdims=True)
        return pos, quats

    def end_positions(self) -> np.ndarray:
        """(n_frames, n_joints, 3) world position of each joint's End Site; NaN rows where there is none."""
        pos, quats = self.world_transforms()
        out = np.full_like(pos, np.nan)
        for i, j in enumerate(self.joints):
            if j.end_site is not None:
                out[:, i] = pos[:, i] + Rotation.from_quat(quats[:, i]).apply(j.end_site)
        return out


# --- the world frame ------------------------------------------------------
# BVH (most exporters): Y up, the actor facing +Z, so +X is the actor's left.
# Ours (SIGNAL.md, "Units after calibration"): right-handed, z up, x = facing,
# hence y = left. The map (x, y, z)_ours = (z, x, y)_bvh is a cyclic axis
# permutation (determinant +1), so handedness is kept.
BVH_TO_WORLD = np.array([[0.0, 0.0, 1.0],
                         [1.0, 0.0, 0.0],
                         [0.0, 1.0, 0.0]])


def bvh_to_world(v: np.ndarray, facing_deg: float = 0.0) -> np.ndarray:
    """Vectors (..., 3) from a Y-up BVH frame to ours (z up, x facing).

    `facing_deg`: the actor's facing in the BVH file, measured about +Y from +Z
    towards +X; the result is turned so that facing becomes our +x.
    """
    w = np.asarray(v, float) @ BVH_TO_WORLD.T
    if facing_deg:
        w = Rotation.from_euler("z", -facing_deg, degrees=True).apply(w.reshape(-1, 3)).reshape(w.shape)
    return w


def bvh_rotation_to_world(quats: np.ndarray) -> Rotation:
    """A BVH-frame orientation (scalar-last quats) as a rotation of our world frame: M · R · Mᵀ."""
    m = Rotation.from_matrix(BVH_TO_WORLD)
    return m * Rotation.from_quat(np.asarray(quats).reshape(-1, 4)) * m.inv()


# --- reading --------------------------------------------------------------
class _Tokens:
    """Whitespace tokens of the HIERARCHY section with their line numbers."""

    def __init__(self, path: str, lines: list[str]):
        self.path = path
        self.items = [(tok, n + 1) for n, line in enumerate(lines) for tok in line.split()]
        self.k = 0

    def error(self, what: str) -> MocapError:
        line = self.items[min(self.k, len(self.items) - 1)][1] if self.items else 1
        return InputError(f"{self.path}: line {line}: malformed BVH, {what}")

    def next(self, what: str = "more") -> str:
        if self.k >= len(self.items):
            raise self.error(f"file ends early (expected {what})")
        self.k += 1
        return self.items[self.k - 1][0]

    def expect(self, literal: str) -> None:
        tok = self.next(repr(literal))
        if tok != literal:
            self.k -= 1
            raise self.error(f"expected {literal!r}, found {tok!r}")

    def peek(self) -> str | None:
        return self.items[self.k][0] if self.k < len(self.items) else None

    def number(self, what: str) -> float:
        tok = self.next(what)
        try:
            return float(tok)
        except ValueError:
            self.k -= 1
            raise self.error(f"expected a number for {what}, found {tok!r}") from None

    def line(self) -> int:
        return self.items[self.k - 1][1]


def _parse_joint(tk: _Tokens, name: str, parent: int, joints: list[Joint]) -> None:
    tk.expect("{")
    tk.expect("OFFSET")
    offset = np.array([tk.number("OFFSET") for _ in range(3)])
    channels: tuple[str, ...] = ()
    if tk.peek() == "CHANNELS":
        tk.next()
        n = tk.number("the channel count")
        if n != int(n) or n < 0:
            raise tk.error(f"channel count must be a whole number, found {n}")
        channels = tuple(tk.next("a channel name") for _ in range(int(n)))
        for c in channels:
            if c not in ROTATION_CHANNELS + POSITION_CHANNELS:
                raise tk.error(f"unknown channel {c!r} on joint {name!r}")
        if len(set(channels)) != len(channels):
            raise tk.error(f"repeated channel on joint {name!r}")
    me = len(joints)
    joints.append(Joint(name, parent, offset, channels))
    while True:
        tok = tk.next("JOINT, End Site or '}'")
        if tok == "}":
            return
        if tok == "JOINT":
            _parse_joint(tk, tk.next("a joint name"), me, joints)
        elif tok == "End":
            tk.expect("Site")
            tk.expect("{")
            tk.expect("OFFSET")
            joints[me].end_site = np.array([tk.number("End Site OFFSET") for _ in range(3)])
            tk.expect("}")
        else:
            tk.k -= 1
            raise tk.error(f"expected JOINT, End Site or '}}' in joint {name!r}, found {tok!r}")


def parse_bvh(text: str, path: str = "<bvh>", root_position: str = "replace") -> Motion:
    """Parse BVH text (any line endings, tabs or spaces)."""
    lines = text.splitlines()  # LF, CRLF, CR and mixtures
    try:
        m_line = next(n for n, line in enumerate(lines) if line.strip() == "MOTION")
    except StopIteration:
        raise InputError(f"{path}: malformed BVH, no MOTION section") from None
    tk = _Tokens(path, lines[:m_line])
    if tk.peek() != "HIERARCHY":
        raise InputError(f"{path}: not a BVH file (does not start with HIERARCHY)")
    tk.next()
    tk.expect("ROOT")
    joints: list[Joint] = []
    _parse_joint(tk, tk.next("the root's name"), -1, joints)
    if tk.peek() is not None:
        raise tk.error(f"unexpected {tk.peek()!r} after the root joint's closing brace")

    n_frames, frame_time, k = None, None, m_line + 1
    while k < len(lines) and (n_frames is None or frame_time is None):
        words = lines[k].split()
        k += 1
        if not words:
            continue
        try:
            if words[0] == "Frames:" and len(words) == 2:
                n_frames = int(words[1])
            elif words[:2] == ["Frame", "Time:"] and len(words) == 3:
                frame_time = float(words[2])
            else:
                raise ValueError
        except ValueError:
            raise InputError(f"{path}: line {k}: malformed BVH, expected 'Frames: N' and "
                             f"'Frame Time: SECONDS', found {lines[k - 1].strip()!r}") from None
    if n_frames is None or frame_time is None:
        raise InputError(f"{path}: malformed BVH, missing 'Frames:' or 'Frame Time:' after MOTION")
    if n_frames < 0 or not frame_time > 0:
        raise InputError(f"{path}: malformed BVH, Frames: {n_frames}, Frame Time: {frame_time}")

    n_ch = sum(len(j.channels) for j in joints)
    data = [line for line in lines[k:] if line and not line.isspace()][:n_frames]
    if len(data) < n_frames:
        raise InputError(f"{path}: truncated BVH, 'Frames: {n_frames}' but {len(data)} data rows")
    frames = _parse_rows(data, n_ch)
    if frames is None:  # a row of another length, or a token numpy's parser refused: say which line
        rows = [(n + 1, line) for n, line in enumerate(lines[k:], start=k) if line.strip()][:n_frames]
        counts = np.array([len(line.split()) for _, line in rows], int)
        if np.any(counts != n_ch):
            line_no, _ = rows[int(np.flatnonzero(counts != n_ch)[0])]
            raise InputError(f"{path}: line {line_no}: malformed BVH, {counts[counts != n_ch][0]} values, "
                             f"expected {n_ch} (one per channel)")
        bad = next((n for n, line in rows if not all(_is_float(x) for x in line.split())), None)
        if bad is not None:
            raise InputError(f"{path}: line {bad}: malformed BVH, a channel value is not a number")
        frames = np.array([float(x) for _, line in rows for x in line.split()]).reshape(n_frames, n_ch)
    return Motion(joints, frame_time, frames, root_position=root_position)


def _parse_rows(rows: list[str], n_ch: int) -> np.ndarray | None:
    """(len(rows), n_ch) the rows' whitespace-separated numbers, parsed and counted per row in
    one C-level pass (np.loadtxt); None unless every row holds n_ch numbers numpy reads."""
    if not rows:
        return np.zeros((0, n_ch))
    if n_ch == 0:
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            values = np.loadtxt(rows, dtype=float, comments=None, ndmin=2)
        except (ValueError, UserWarning):
            return None
    return values if values.shape == (len(rows), n_ch) else None


def _is_float(s: str) -> bool:
    try:
        float(s)
        return True
    except ValueError:
        return False


def read_bvh(path: str | os.PathLike, root_position: str = "replace") -> Motion:
    """Read a BVH file; any malformation is one InputError line naming the file and line."""
    path = os.fspath(path)
    with open_input(path, "a BVH file") as f:
        raw = f.read()
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    return parse_bvh(text, path, root_position)


# --- writing --------------------------------------------------------------
def format_bvh(motion: Motion) -> str:
    """BVH text (tabs, LF) that parse_bvh reads back to the same channels (to ~1e-9 relative)."""
    return "".join(_bvh_parts(motion))


def _bvh_parts(motion: Motion):
    """format_bvh's text in pieces: the hierarchy, then the frame rows a block at a time."""
    yield _hierarchy(motion)
    yield from _motion_blocks(_file_order(motion))


def _hierarchy(motion: Motion) -> str:
    out = ["HIERARCHY"]

    def num(v: float) -> str:
        return _NUMBER % v

    def emit(i: int, depth: int) -> None:
        j = motion.joints[i]
        pad = "\t" * depth
        out.append(f"{pad}{'ROOT' if j.parent < 0 else 'JOINT'} {j.name}")
        out.append(pad + "{")
        out.append(f"{pad}\tOFFSET {' '.join(num(v) for v in j.offset)}")
        if j.channels:
            out.append(f"{pad}\tCHANNELS {len(j.channels)} {' '.join(j.channels)}")
        for c in motion.children(i):
            emit(c, depth + 1)
        if j.end_site is not None:
            out.extend([f"{pad}\tEnd Site", f"{pad}\t{{",
                        f"{pad}\t\tOFFSET {' '.join(num(v) for v in j.end_site)}", f"{pad}\t}}"])
        out.append(pad + "}")

    roots = [i for i, j in enumerate(motion.joints) if j.parent < 0]
    if len(roots) != 1:
        raise MocapError(f"BVH motion must have exactly one root joint, has {len(roots)}")
    emit(roots[0], 0)
    out += ["MOTION", f"Frames: {motion.n_frames}", f"Frame Time: {motion.frame_time!r}"]
    return "\n".join(out) + "\n"


def _motion_blocks(frames: np.ndarray):
    """The frame rows as text, one format applied to a block of rows at once (a Python loop per
    value costs ~1 µs each: seconds for a long take)."""
    n, n_ch = frames.shape
    if n and n_ch == 0:
        yield "\n" * n
        return
    row = " ".join([_NUMBER] * n_ch) + "\n"
    for i in range(0, n, _BLOCK_ROWS):
        p = frames[i:i + _BLOCK_ROWS]
        yield (row * len(p)) % tuple(p.ravel().tolist())


def _file_order(motion: Motion) -> np.ndarray:
    """Frame columns reordered to the depth-first joint order the writer emits."""
    order: list[int] = []

    def visit(i: int) -> None:
        order.append(i)
        for c in motion.children(i):
            visit(c)

    visit(next(i for i, j in enumerate(motion.joints) if j.parent < 0))
    cols = motion._columns
    return np.concatenate([motion.frames[:, cols[i]] for i in order], axis=1) if order else motion.frames


def write_bvh(path: str | os.PathLike, motion: Motion) -> None:
    with open(path, "w", newline="\n") as f:
        for part in _bvh_parts(motion):  # a block at a time: no second copy of a long take's text
            f.write(part)
