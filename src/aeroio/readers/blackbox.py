"""Binary blackbox logs (``.bbl``, ``.bfl``, ``.txt``) of Betaflight, INAV, Cleanflight and their
derivatives (Indiflight): a decoder of aeroio's own, written from the format's documentation (the
"Blackbox flight data recorder" by Nicholas Sherlock, data version 2).

A file holds one *session* per arming, each a text header (lines ``H key:value``) followed by
binary frames, each one marker byte then its fields:

* ``I`` intra frame (every field coded against zero) and ``P`` inter frame (coded against the
  previous one or two main frames): the main loop's fields, named by ``H Field I name``;
* ``S`` slow frames (flight mode and state flags), ``G`` GPS frames, ``H`` GPS home frames;
* ``E`` events (sync beep, logging resume, flight mode, disarm, end of log).

Every field has an *encoding* (how its bytes hold an integer) and a *predictor* (what the integer
is added to); both are listed per field in the header. A frame is accepted only when the byte
after it starts another frame (or the session ends) and it is at most :data:`MAX_FRAME` bytes
long; otherwise it is corrupt, decoding resumes one byte after its start and waits for the next
intra frame, as the reference decoder does. Main frames whose iteration or time goes backwards or
jumps too far are refused the same way. Counts of both are returned with the frames. A session
that ends without the end-of-log event was cut off (power lost in flight, an incomplete copy): it
is read to its last whole frame, and a frame cut at the end is not counted as corrupt.

The decoding loop is compiled with numba (a 40 s Indiflight log holds 20 000 frames of 171
fields).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numba import njit

from aeroio.errors import LogError

SESSION_MARKER = b"H Product:Blackbox flight data recorder by Nicholas Sherlock\n"
"""First header line of every session."""
MAX_FRAME = 256
"""Longest frame Betaflight writes, bytes: a longer one is corrupt. Logs of many fields
(Indiflight's 171) write longer intra frames: the limit is then the longest the field list can
code (:func:`max_frame`)."""
MAX_TIME_JUMP_US = 10_000_000
"""A main frame more than this after the previous one is corrupt (µs)."""
MAX_ITERATION_JUMP = 5000
"""A main frame more loop iterations than this after the previous one is corrupt."""

# predictors (field values are added to them)
P_ZERO, P_PREVIOUS, P_STRAIGHT, P_AVERAGE2, P_MINTHROTTLE, P_MOTOR0, P_INC = 0, 1, 2, 3, 4, 5, 6
P_HOME, P_1500, P_VBATREF, P_LAST_MAIN_TIME, P_MINMOTOR, P_HOME1 = 7, 8, 9, 10, 11, 256
# encodings
E_SVB, E_UVB, E_NEG14, E_TAG8_8SVB, E_TAG2_3S32, E_TAG8_4S16, E_NULL = 0, 1, 3, 6, 7, 8, 9
ENCODINGS = {E_SVB, E_UVB, E_NEG14, E_TAG8_8SVB, E_TAG2_3S32, E_TAG8_4S16, E_NULL}
PREDICTORS = {P_ZERO, P_PREVIOUS, P_STRAIGHT, P_AVERAGE2, P_MINTHROTTLE, P_MOTOR0, P_INC, P_HOME,
              P_1500, P_VBATREF, P_LAST_MAIN_TIME, P_MINMOTOR}
# events
EV_SYNC_BEEP, EV_INFLIGHT_ADJUST, EV_RESUME, EV_DISARM, EV_FLIGHT_MODE, EV_LOG_END = (
    0, 13, 14, 15, 30, 255)

_END_MESSAGE = np.frombuffer(b"End of log\x00", dtype=np.uint8).copy()
_MARKERS = np.zeros(256, dtype=np.int64)
for _i, _c in enumerate(b"IPSGHE"):
    _MARKERS[_c] = _i + 1  # 1 I, 2 P, 3 S, 4 G, 5 H, 6 E


@dataclass(frozen=True)
class FrameDef:
    """One frame type's field names, signedness, predictors and encodings."""

    names: tuple[str, ...]
    signed: np.ndarray
    predictor: np.ndarray
    encoding: np.ndarray


@dataclass
class Session:
    """One decoded session (arming) of a blackbox file.

    ``main`` (N, F) int64 field values of the accepted I and P frames, columns ``main_names``;
    ``gps`` (G, F_G) and ``gps_at`` (G,) the index of the main frame each GPS frame followed;
    ``slow`` and ``slow_at`` likewise; ``header`` every ``H`` line; ``corrupt`` frames skipped;
    ``ended``: the session closes with the end-of-log event (else it was cut off)."""

    index: int
    header: dict[str, str]
    main_names: tuple[str, ...]
    main: np.ndarray
    gps_names: tuple[str, ...] = ()
    gps: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), np.int64))
    gps_at: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    slow_names: tuple[str, ...] = ()
    slow: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), np.int64))
    slow_at: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    corrupt: int = 0
    ended: bool = False

    def column(self, name: str) -> np.ndarray:
        """Main-frame field ``name`` (N,) int64."""
        return self.main[:, self.main_names.index(name)]

    @property
    def duration(self) -> float:
        """Span of the main frames' ``time`` field, s (0 without frames)."""
        if self.main.shape[0] < 2 or "time" not in self.main_names:
            return 0.0
        t = self.column("time")
        return float(t[-1] - t[0]) * 1e-6


def is_blackbox(path: Path) -> bool:
    """Whether ``path`` starts like a binary blackbox log (its first session marker within the
    first 4 KiB)."""
    try:
        with Path(path).open("rb") as f:
            return SESSION_MARKER[:40] in f.read(4096)
    except OSError:
        return False


def _ints(value: str, n: int, what: str, file: str) -> np.ndarray:
    try:
        out = np.array([int(x) for x in value.split(",")], dtype=np.int64)
    except ValueError:
        raise LogError(f"header {what} is not a list of integers", file=file) from None
    if out.size != n:
        raise LogError(f"header {what} lists {out.size} values for {n} fields", file=file)
    return out


def _frame_def(header: dict[str, str], kind: str, file: str, signed_from: str | None = None
               ) -> FrameDef | None:
    names_key = f"Field {signed_from or kind} name"
    if names_key not in header:
        return None
    names = tuple(header[names_key].split(","))
    n = len(names)
    sign_key = f"Field {signed_from or kind} signed"
    signed = (_ints(header[sign_key], n, sign_key, file) if sign_key in header
              else np.zeros(n, np.int64))
    pred = _ints(header.get(f"Field {kind} predictor", ""), n, f"Field {kind} predictor", file)
    enc = _ints(header.get(f"Field {kind} encoding", ""), n, f"Field {kind} encoding", file)
    for codes, known, what in ((enc, ENCODINGS, "encoding"), (pred, PREDICTORS, "predictor")):
        bad = [int(c) for c in codes if int(c) not in known]
        if bad:
            raise LogError(f"{kind} frames use {what} {bad[0]}, which this decoder does not know "
                           f"(known: {sorted(known)})", file=file)
    if kind == "G":  # the second of a latitude/longitude pair is predicted from home[1]
        pred = pred.copy()
        for i in range(1, n):
            if pred[i - 1] == P_HOME and pred[i] == P_HOME:
                pred[i] = P_HOME1
    return FrameDef(names, signed, pred, enc)


def _header(data: bytes, start: int, end: int) -> tuple[dict[str, str], int]:
    """The ``H key:value`` lines from ``start`` and the offset where the frames begin."""
    header: dict[str, str] = {}
    pos = start
    while pos < end and data.startswith(b"H ", pos):
        nl = data.find(b"\n", pos, min(end, pos + 4096))
        if nl < 0:
            break
        line = data[pos + 2:nl].decode("latin-1")
        if ":" not in line or "\x00" in line:
            break
        key, _, value = line.partition(":")
        header[key] = value.strip()
        pos = nl + 1
    return header, pos


# ---------------------------------------------------------------------------------------------
# compiled decoding


@njit(cache=True)
def _uvb(d, pos, end):
    """Unsigned variable-byte integer at ``pos``: (value, new pos); pos = -1 past the end."""
    result = np.int64(0)
    shift = 0
    for _ in range(5):
        if pos >= end:
            return np.int64(0), -1
        c = np.int64(d[pos])
        pos += 1
        result |= (c & 0x7F) << shift
        if c < 128:
            return result & 0xFFFFFFFF, pos
        shift += 7
    return np.int64(0), pos


@njit(cache=True)
def _zigzag(u):
    return (u >> 1) ^ -(u & 1)


@njit(cache=True)
def _sext(v, bits):
    sign = np.int64(1) << (bits - 1)
    v &= (np.int64(1) << bits) - 1
    return (v ^ sign) - sign


@njit(cache=True)
def _byte(d, pos, end):
    if pos >= end:
        return np.int64(0), -1
    return np.int64(d[pos]), pos + 1


@njit(cache=True)
def _tag2_3s32(d, pos, end, out):
    lead, pos = _byte(d, pos, end)
    if pos < 0:
        return pos
    sel = lead >> 6
    if sel == 0:
        out[0] = _sext(lead >> 4, 2)
        out[1] = _sext(lead >> 2, 2)
        out[2] = _sext(lead, 2)
    elif sel == 1:
        out[0] = _sext(lead, 4)
        b, pos = _byte(d, pos, end)
        out[1] = _sext(b >> 4, 4)
        out[2] = _sext(b, 4)
    elif sel == 2:
        out[0] = _sext(lead, 6)
        b, pos = _byte(d, pos, end)
        out[1] = _sext(b, 6)
        b, pos = _byte(d, pos, end)
        out[2] = _sext(b, 6)
    else:
        for i in range(3):
            size = (lead & 3) + 1  # 1..4 bytes, little-endian
            v = np.int64(0)
            for k in range(size):
                b, pos = _byte(d, pos, end)
                v |= b << (8 * k)
            out[i] = _sext(v, 8 * size)
            lead >>= 2
    return pos


@njit(cache=True)
def _tag8_4s16(d, pos, end, out):
    """Data version 2 layout: a selector byte, then four fields of 0, 4, 8 or 16 bits packed by
    nibbles, most significant first."""
    sel, pos = _byte(d, pos, end)
    nibble = False
    buf = np.int64(0)
    for i in range(4):
        kind = sel & 3
        if kind == 0:
            out[i] = 0
        elif kind == 1:
            if not nibble:
                buf, pos = _byte(d, pos, end)
                out[i] = _sext(buf >> 4, 4)
                nibble = True
            else:
                out[i] = _sext(buf, 4)
                nibble = False
        elif kind == 2:
            if not nibble:
                b, pos = _byte(d, pos, end)
                out[i] = _sext(b, 8)
            else:
                c = (buf << 4) & 0xFF
                buf, pos = _byte(d, pos, end)
                out[i] = _sext(c | (buf >> 4), 8)
        else:
            if not nibble:
                b1, pos = _byte(d, pos, end)
                b2, pos = _byte(d, pos, end)
                out[i] = _sext((b1 << 8) | b2, 16)
            else:
                b1, pos = _byte(d, pos, end)
                b2, pos = _byte(d, pos, end)
                out[i] = _sext(((buf & 0xF) << 12) | (b1 << 4) | (b2 >> 4), 16)
                buf = b2
        sel >>= 2
        if pos < 0:
            return pos
    return pos


@njit(cache=True)
def _frame(d, pos, end, pred, enc, signed, cur, prev, prev2, have_prev, skipped, consts, home,
           last_time):
    """Decode one frame's fields into ``cur``; returns the position after it (-1: ran out)."""
    n = pred.size
    vals = np.zeros(8, np.int64)
    i = 0
    while i < n:
        if pred[i] == P_INC:
            cur[i] = skipped + 1 + (prev[i] if have_prev else 0)
            i += 1
            continue
        e = enc[i]
        group = 1
        if e == E_SVB:
            u, pos = _uvb(d, pos, end)
            vals[0] = _zigzag(u)
        elif e == E_UVB:
            u, pos = _uvb(d, pos, end)
            vals[0] = u
        elif e == E_NEG14:
            u, pos = _uvb(d, pos, end)
            vals[0] = -_sext(u, 14)
        elif e == E_TAG8_4S16:
            pos = _tag8_4s16(d, pos, end, vals)
            group = 4
        elif e == E_TAG2_3S32:
            pos = _tag2_3s32(d, pos, end, vals)
            group = 3
        elif e == E_TAG8_8SVB:
            j = i + 1
            while j < i + 8 and j < n and enc[j] == E_TAG8_8SVB:
                j += 1
            group = j - i
            if group == 1:
                u, pos = _uvb(d, pos, end)
                vals[0] = _zigzag(u)
            else:
                head, pos = _byte(d, pos, end)
                for k in range(group):
                    if pos >= 0 and (head >> k) & 1:
                        u, pos = _uvb(d, pos, end)
                        vals[k] = _zigzag(u)
                    else:
                        vals[k] = 0
        else:  # E_NULL
            vals[0] = 0
        if pos < 0:
            return -1
        for k in range(group):
            f = i + k
            if f >= n:
                break
            v = vals[k]
            p = pred[f]
            if p == P_PREVIOUS:
                v += prev[f] if have_prev else 0
            elif p == P_STRAIGHT:
                v += (2 * prev[f] - prev2[f]) if have_prev else 0
            elif p == P_AVERAGE2:
                v += ((prev[f] + prev2[f]) // 2 if prev[f] + prev2[f] >= 0
                      else -((-(prev[f] + prev2[f])) // 2)) if have_prev else 0
            elif p == P_MINTHROTTLE:
                v += consts[0]
            elif p == P_MOTOR0:
                v += cur[consts[3]] if consts[3] >= 0 else 0
            elif p == P_1500:
                v += 1500
            elif p == P_VBATREF:
                v += consts[1]
            elif p == P_MINMOTOR:
                v += consts[2]
            elif p == P_HOME:
                v += home[0]
            elif p == P_HOME1:
                v += home[1]
            elif p == P_LAST_MAIN_TIME:
                v += last_time
            if signed[f]:
                v = _sext(v, 32)
            else:
                v &= 0xFFFFFFFF
            cur[f] = v
        i += group
    return pos


@njit(cache=True)
def _grow(a, rows):
    if rows < a.shape[0]:
        return a
    b = np.zeros((2 * a.shape[0], a.shape[1]), np.int64)
    b[:a.shape[0]] = a
    return b


@njit(cache=True)
def _append(rows, at, n, values, width, n_main):
    """``rows``/``at`` with row ``n`` set to ``values[:width]`` and the main-frame count."""
    rows = _grow(rows, n)
    if n >= at.size:
        at = np.concatenate((at, np.zeros(at.size, np.int64)))
    rows[n, :width] = values[:width]
    at[n] = n_main
    return rows, at


@njit(cache=True)
def _decode(d, start, end, markers, ip, ie, pp, pe, msigned, sp, se, ssigned, gp, ge, gsigned,
            hp, he, hsigned, consts, p_interval, max_len):
    """Decode a session's frames. Returns main rows, slow rows (+ main index), GPS rows (+ main
    index), the count of corrupt frames, of the frames that ran past the end (a file cut off
    mid-frame, where no end-of-log event follows) and whether the end-of-log event was seen."""
    nf = ip.size
    main = np.zeros((1024, nf), np.int64)
    slow = np.zeros((16, max(sp.size, 1)), np.int64)
    slow_at = np.zeros(16, np.int64)
    gps = np.zeros((16, max(gp.size, 1)), np.int64)
    gps_at = np.zeros(16, np.int64)
    n_main = 0
    n_slow = 0
    n_gps = 0
    cur = np.zeros(nf, np.int64)
    prev = np.zeros(nf, np.int64)
    prev2 = np.zeros(nf, np.int64)
    scur = np.zeros(max(sp.size, 1), np.int64)
    gcur = np.zeros(max(gp.size, 1), np.int64)
    hcur = np.zeros(max(hp.size, 1), np.int64)
    home = np.zeros(2, np.int64)
    valid = False
    have_prev = False
    last_iter = np.int64(-1)
    last_time = np.int64(-1)
    rollover = np.int64(0)
    corrupt = 0
    tail = 0
    ended = False
    it_col = consts[4]
    t_col = consts[5]
    pos = start
    while pos < end:
        kind = markers[d[pos]]
        fstart = pos + 1
        if kind == 0:  # not a frame: skip the byte, the main stream needs an I frame
            valid = False
            pos += 1
            continue
        npos = -1
        ok_event = True
        if kind == 1:
            npos = _frame(d, fstart, end, ip, ie, msigned, cur, prev, prev2, have_prev, 0,
                          consts, home, last_time)
        elif kind == 2:
            skipped = p_interval - 1 if p_interval > 0 else 0
            npos = _frame(d, fstart, end, pp, pe, msigned, cur, prev, prev2, have_prev,
                          skipped, consts, home, last_time)
        elif kind == 3:
            npos = _frame(d, fstart, end, sp, se, ssigned, scur, scur, scur, False, 0, consts,
                          home, last_time)
        elif kind == 4:
            npos = _frame(d, fstart, end, gp, ge, gsigned, gcur, gcur, gcur, False, 0, consts,
                          home, last_time)
        elif kind == 5:
            npos = _frame(d, fstart, end, hp, he, hsigned, hcur, hcur, hcur, False, 0, consts,
                          home, last_time)
        else:  # event
            ev, npos = _byte(d, fstart, end)
            if npos >= 0:
                if ev == EV_SYNC_BEEP or ev == EV_DISARM:
                    _, npos = _uvb(d, npos, end)
                elif ev == EV_INFLIGHT_ADJUST:
                    fn, npos = _byte(d, npos, end)
                    if npos >= 0:
                        if fn > 127:
                            npos = npos + 4 if npos + 4 <= end else -1
                        else:
                            _, npos = _uvb(d, npos, end)
                elif ev == EV_RESUME:
                    li, npos = _uvb(d, npos, end)
                    if npos >= 0:
                        lt, npos = _uvb(d, npos, end)
                        if npos >= 0:
                            last_iter = li
                            last_time = lt + rollover
                elif ev == EV_FLIGHT_MODE:
                    _, npos = _uvb(d, npos, end)
                    if npos >= 0:
                        _, npos = _uvb(d, npos, end)
                elif ev == EV_LOG_END:
                    if npos + 11 <= end:
                        same = True
                        for k in range(11):
                            if d[npos + k] != _END_MESSAGE[k]:
                                same = False
                        if same:
                            ended = True
                            break
                    ok_event = False
                else:
                    ok_event = False
        # a frame is complete when the next byte starts a frame (or the session ends)
        complete = (npos >= 0 and npos - fstart <= max_len and ok_event
                    and (npos >= end or markers[d[npos]] != 0))
        if not complete:
            if npos < 0 and fstart + max_len >= end:
                tail += 1  # ran past the end: a frame cut off there, if no end marker follows
                if kind <= 2:
                    valid = False
            elif kind <= 2:
                corrupt += 1
                valid = False
            elif kind != 6:
                corrupt += 1
            pos = fstart  # resynchronise one byte after the bad frame's start
            continue
        pos = npos
        if kind == 1 or kind == 2:
            if kind == 2 and not valid:
                continue
            # 32-bit microsecond time rolls over after 71.6 minutes
            if last_time >= 0 and t_col >= 0:
                tw = cur[t_col] & 0xFFFFFFFF
                lw = last_time & 0xFFFFFFFF
                if tw < lw and ((tw - lw) & 0xFFFFFFFF) < MAX_TIME_JUMP_US:
                    rollover += np.int64(1) << 32
            if t_col >= 0:
                cur[t_col] = (cur[t_col] & 0xFFFFFFFF) + rollover
            ok = True
            if last_iter >= 0 and it_col >= 0 and t_col >= 0:
                it = cur[it_col]
                ok = (it >= last_iter and it < last_iter + MAX_ITERATION_JUMP
                      and cur[t_col] >= last_time and cur[t_col] < last_time + MAX_TIME_JUMP_US)
            if kind == 1:
                valid = ok
            elif not ok:
                valid = False
            if not valid:
                have_prev = False
                continue
            if it_col >= 0:
                last_iter = cur[it_col]
            if t_col >= 0:
                last_time = cur[t_col]
            main = _grow(main, n_main)
            main[n_main] = cur
            n_main += 1
            if kind == 1:
                prev2[:] = cur
            else:
                prev2[:] = prev
            prev[:] = cur
            have_prev = True
        elif kind == 3:
            slow, slow_at = _append(slow, slow_at, n_slow, scur, sp.size, n_main)
            n_slow += 1
        elif kind == 4:
            gps, gps_at = _append(gps, gps_at, n_gps, gcur, gp.size, n_main)
            n_gps += 1
        elif kind == 5:
            home[0] = hcur[0]
            home[1] = hcur[1] if hp.size > 1 else 0
    return (main[:n_main], slow[:n_slow, :sp.size], slow_at[:n_slow], gps[:n_gps, :gp.size],
            gps_at[:n_gps], corrupt, tail, ended)


def max_frame(n_fields: int) -> int:
    """Longest valid frame of ``n_fields`` fields, bytes: :data:`MAX_FRAME`, or 5 bytes (the
    longest variable-byte integer) per field when that is more."""
    return max(MAX_FRAME, 5 * n_fields + 1)


def _empty_def() -> FrameDef:
    z = np.zeros(0, np.int64)
    return FrameDef((), z, z, z)


def _header_int(header: dict[str, str], key: str, default: int) -> int:
    try:
        return int(header.get(key, str(default)).split(",")[0])
    except ValueError:
        return default


def session_offsets(data: bytes) -> list[int]:
    """Byte offsets of every session's first header line."""
    out = []
    pos = data.find(SESSION_MARKER)
    while pos >= 0:
        out.append(pos)
        pos = data.find(SESSION_MARKER, pos + len(SESSION_MARKER))
    return out


def decode_session(data: bytes, start: int, end: int, index: int, file: str) -> Session:
    """Decode the session in ``data[start:end]`` (see the module docstring)."""
    header, pos = _header(data, start, end)
    i_def = _frame_def(header, "I", file)
    if i_def is None:
        raise LogError(f"session {index} has no main-frame field definitions (H Field I name)",
                       file=file)
    p_def = _frame_def(header, "P", file, signed_from="I")
    p_def = FrameDef(i_def.names, i_def.signed, p_def.predictor, p_def.encoding) if p_def \
        else i_def
    s_def = _frame_def(header, "S", file) or _empty_def()
    g_def = _frame_def(header, "G", file) or _empty_def()
    h_def = _frame_def(header, "H", file) or _empty_def()
    names = i_def.names
    motor_low = _header_int(header, "motorOutput", _header_int(header, "minthrottle", 1150))
    consts = np.array([
        _header_int(header, "minthrottle", 1150), _header_int(header, "vbatref", 4095),
        motor_low, names.index("motor[0]") if "motor[0]" in names else -1,
        names.index("loopIteration") if "loopIteration" in names else -1,
        names.index("time") if "time" in names else -1,
    ], dtype=np.int64)
    p_int = header.get("P interval", "1")
    if "/" in p_int:  # old firmware: "num/denom" of the loops logged
        num, _, den = p_int.partition("/")
        p_interval = max(1, round(int(den or 1) / max(int(num or 1), 1)))
    else:
        p_interval = max(1, _header_int(header, "P interval", 1))
    d = np.frombuffer(data, dtype=np.uint8)
    main, slow, slow_at, gps, gps_at, corrupt, tail, ended = _decode(
        d, pos, end, _MARKERS, i_def.predictor, i_def.encoding, p_def.predictor, p_def.encoding,
        i_def.signed, s_def.predictor, s_def.encoding, s_def.signed, g_def.predictor,
        g_def.encoding, g_def.signed, h_def.predictor, h_def.encoding, h_def.signed, consts,
        p_interval, max_frame(len(names)))
    return Session(index=index, header=header, main_names=names, main=main,
                   gps_names=g_def.names, gps=gps, gps_at=gps_at, slow_names=s_def.names,
                   slow=slow, slow_at=slow_at,
                   corrupt=int(corrupt) + (int(tail) if ended else 0), ended=bool(ended))


def read_sessions(path: str | Path) -> list[Session]:
    """Every session of a binary blackbox file, decoded, in file order (index from 1)."""
    path = Path(path)
    file = str(path)
    if not path.exists():
        raise LogError("file not found", file=file)
    data = path.read_bytes()
    starts = session_offsets(data)
    if not starts:
        raise LogError("not a blackbox log (no 'H Product:Blackbox flight data recorder' "
                       "header)", file=file)
    bounds = [*starts, len(data)]
    return [decode_session(data, a, b, i + 1, file) for i, (a, b) in
            enumerate(itertools.pairwise(bounds))]
