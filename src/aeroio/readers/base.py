"""What every reader shares: turning arrays in aeroio's conventions into a checked FlightLog."""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from aeroio.errors import LogError
from aeroio.geometry import FRD_TO_FLU, G0, NED_TO_ENU, median_interval, median_rate, wxyz_to_xyzw
from aeroio.log.align import align_reference
from aeroio.log.clean import GapPolicy, drop_duplicate_times, drop_rotor_dropouts, prepare
from aeroio.log.types import SENSOR_FIELDS, FlightLog, GroundTruth, Imu, Platform, Rotors


def ned_to_enu(x: np.ndarray) -> np.ndarray:
    """(N, 3) vectors in NED → ENU."""
    return np.asarray(x, dtype=np.float64) @ NED_TO_ENU.T


def frd_to_flu(x: np.ndarray) -> np.ndarray:
    """(N, 3) body vectors in FRD → FLU."""
    return np.asarray(x, dtype=np.float64) @ FRD_TO_FLU.T


def ned_frd_to_enu_flu(R_ned_frd: np.ndarray) -> np.ndarray:
    """(N, 3, 3) attitudes FRD body → NED world (PX4, ArduPilot) → (N, 4) x,y,z,w quaternions
    FLU body → ENU world: R_ENU←FLU = NED_TO_ENU · R_NED←FRD · FRD_TO_FLUᵀ."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(NED_TO_ENU @ R_ned_frd @ FRD_TO_FLU.T).as_quat()


def ned_frd_quat_to_enu_flu(q_wxyz: np.ndarray) -> np.ndarray:
    """:func:`ned_frd_to_enu_flu` of (N, 4) w,x,y,z quaternions (PX4's order)."""
    from scipy.spatial.transform import Rotation

    return ned_frd_to_enu_flu(Rotation.from_quat(wxyz_to_xyzw(q_wxyz)).as_matrix())


MIN_IMU_RATE = 100.0
"""Hz: odometry needs the IMU at least this fast (the network's 1 s window holds 100 samples)."""
LOGGER_DROPOUT = 0.4
"""s: flight-controller logger dropouts in the IMU up to this long are bridged by interpolation
(the filter propagates through them and its covariance grows with the time); longer ones split
the log, and the longest part is read."""


def fast_enough(rate: float) -> bool:
    """Whether an IMU logged at ``rate`` Hz (its median) serves odometry: at least
    :data:`MIN_IMU_RATE`, less a 10 % margin for timing jitter."""
    return rate >= 0.9 * MIN_IMU_RATE


def require_imu_rate(t: np.ndarray, *, file: str, how: str) -> float:
    """The IMU's median rate, Hz; a :class:`LogError` naming the rate and ``how`` (the
    flight-controller parameter that logs it faster) when it is not :func:`fast_enough`."""
    t = np.asarray(t, dtype=np.float64)
    if t.size < 2:
        raise LogError("fewer than two IMU samples", file=file, stream="imu")
    rate = median_rate(t)
    if not fast_enough(rate):
        raise LogError(f"IMU logged at {rate:.1f} Hz, too slow for odometry (≥ "
                       f"{MIN_IMU_RATE:.0f} Hz): {how}", file=file, stream="imu")
    return rate


FC_SOURCES = ("px4", "px4-gps", "ardupilot", "ardupilot-gps", "blackbox")
"""Readers of flight-controller logs held to :func:`fc_policy`."""


def fc_policy(policy: GapPolicy | None) -> GapPolicy:
    """The gap policy of a flight-controller log: the caller's, else IMU gaps up to
    :data:`LOGGER_DROPOUT` bridged (and reference and rotor gaps up to a dropout plus the 10 Hz
    period of a logged estimate or motor output: the logger drops every topic at once)."""
    slow = LOGGER_DROPOUT + 0.1
    return policy if policy is not None else GapPolicy(imu=LOGGER_DROPOUT, rotors=slow, gt=slow)


MOCAP_RELAY_SOURCES = ("blackbox", "crazyflie")
"""Readers whose reference is motion capture held by the flight controller between updates
(held up to :data:`MOCAP_GAP`, :func:`mocap_policy`)."""


def reader_policy(source: str, policy: GapPolicy | None) -> GapPolicy:
    """The gap policy the reader of ``source`` logs holds them to, from the caller's (or
    none): flight-controller logs bridge logger dropouts, relayed mocap its holds. Slow
    streams are raised further per log (:func:`slow_stream_policy`)."""
    if source in FC_SOURCES:
        policy = fc_policy(policy)
    if source in MOCAP_RELAY_SOURCES:
        policy = mocap_policy(policy)[0]
    return policy or GapPolicy()


SPLIT_NOTE = "split the log into"
"""Words of the repair :func:`longest_imu_part` records when IMU gaps split a log."""


def longest_imu_part(t: np.ndarray, policy: GapPolicy, *, file: str
                     ) -> tuple[float, float, list[str]]:
    """Span (t_a, t_b) s of the longest run of IMU samples ``t`` without a gap above the
    policy's IMU limit, and the sentence naming the parts when the log has several (logging
    resumed, or several sessions in one file)."""
    edges = run_edges(t, policy.imu)
    if edges.size == 2:
        return float(t[0]), float(t[-1]), []
    k = int(np.argmax(np.diff(edges)))
    a, b = int(edges[k]), int(edges[k + 1])
    parts = ", ".join(f"{t[i]:.1f}..{t[j - 1]:.1f} s" for i, j in itertools.pairwise(edges))
    longest = float(np.diff(t).max())
    return float(t[a]), float(t[b - 1]), [
        f"imu: {edges.size - 2} gaps over the {policy.imu * 1e3:.0f} ms limit (longest "
        f"{longest:.1f} s) {SPLIT_NOTE} {edges.size - 1} parts ({parts}): read the longest, "
        f"{t[a]:.1f}..{t[b - 1]:.1f} s (--max-imu-gap bridges longer gaps)"]


def crop_streams(t_a: float, t_b: float, imu: tuple, rotors: tuple | None, gt: tuple | None
                 ) -> tuple[tuple, tuple | None, tuple | None]:
    """The (t, *fields) tuples of each stream cut to ``t_a <= t <= t_b``."""
    def cut(x):
        if x is None:
            return None
        keep = (x[0] >= t_a) & (x[0] <= t_b)
        return tuple(np.asarray(a)[keep] if np.ndim(a) else a for a in x)  # flags stay

    return cut(imu), cut(rotors), cut(gt)


def build_log(
    *,
    file: str,
    name: str,
    source: str,
    imu: tuple[np.ndarray, np.ndarray, np.ndarray],
    rotors: tuple[np.ndarray, np.ndarray] | None = None,
    collective: bool = False,
    command: bool = False,
    gt: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None,
    platform: Platform | None = None,
    conversions: Sequence[str] = (),
    repairs: Sequence[str] = (),
    policy: GapPolicy | None = None,
    split: bool = False,
    sensors: dict[str, tuple] | None = None,
    **extra: Any,
) -> FlightLog:
    """Apply the standard repairs and gap checks to each stream, then construct and validate the
    log. Arrays must already be in aeroio's units and frames:

    imu: (t (N,) s, acc (N,3) m/s² body FLU, gyr (N,3) rad/s body FLU);
    rotors: (t (M,) s, speed (M,n) rad/s, or with ``command`` motor commands 0..1); gt: (t (K,)
    s, p (K,3) m world, q (K,4) xyzw, v (K,3) m/s world). ``split``: IMU gaps over the policy's
    limit split the log and the longest part is
    read (flight-controller logs: logger resumes, several sessions in a file). ``sensors``: the
    aiding sensors by name, "mag": (t, field µT body FLU), "baro": (t, height m), "gps": (t,
    p m ENU, v m/s ENU[, whether v's up component was measured]); their gaps are no error
    (the filter has fewer updates), duplicated times are dropped and a sensor with under two
    samples left is absent (both said). ``repairs``: what the reader itself repaired, said
    first."""
    policy = policy or GapPolicy()
    repairs = list(repairs)
    if split:
        t_a, t_b, said = longest_imu_part(np.asarray(imu[0], np.float64), policy, file=file)
        if said:
            imu, rotors, gt = crop_streams(t_a, t_b, imu, rotors, gt)
            sensors = {k: crop_streams(t_a, t_b, v, None, None)[0]
                       for k, v in (sensors or {}).items()}
            repairs += said
            if gt is not None and np.asarray(gt[0]).size < 2:
                gt = None
                repairs.append("gt: no reference in the part read")

    def stream(label: str, t: np.ndarray, **fields: np.ndarray) -> dict[str, np.ndarray]:
        t2, f2, notes = prepare(label, np.asarray(t, dtype=np.float64),
                                {k: np.asarray(v, dtype=np.float64) for k, v in fields.items()},
                                file, policy)
        repairs.extend(notes)
        return {"t": t2, **f2}

    imu_s = Imu(**stream("imu", imu[0], acc=imu[1], gyr=imu[2]))
    require_acc_unit(imu_s.acc, file)
    rot_s = None
    if rotors is not None:
        t_r, w = np.asarray(rotors[0], np.float64), np.asarray(rotors[1], np.float64)
        if not command and not collective and t_r.size == w.shape[0]:
            keep, said = drop_rotor_dropouts(t_r, w, policy)
            t_r, w = t_r[keep], w[keep]
            repairs.extend(said)
        rot_s = Rotors(**stream("rotors", t_r, speed=w), collective=collective,
                       command=command)
    gt_s = None
    if gt is not None:
        gt_s = GroundTruth(**stream("gt", gt[0], p=gt[1], q=gt[2], v=gt[3]))
    aids: dict[str, Any] = {}
    for key, x in (sensors or {}).items():
        cls, names = SENSOR_FIELDS[key]
        flags = {"vertical": bool(x[1 + len(names)])} if len(x) > 1 + len(names) else {}
        t, fields, notes = drop_duplicate_times(key, np.asarray(x[0], np.float64),
                                                {k: np.asarray(v, np.float64) for k, v in
                                                 zip(names, x[1:1 + len(names)], strict=True)})
        repairs.extend(notes)
        if t.size < 2:
            repairs.append(f"{key}: fewer than two samples, left out")
            continue
        aids[key] = cls(t, *fields.values(), **flags)
    log = FlightLog(name=name, imu=imu_s, rotors=rot_s, gt=gt_s, source=source, origin=file,
                    platform=platform or Platform(), conversions=tuple(conversions),
                    repairs=tuple(repairs), **aids, **extra)
    return align_reference(log)  # a rigid body defined off the IMU (aeroio.log.align)



ACC_UNIT_RANGE = (G0 / 3, 3 * G0)
"""m/s²: the median |specific force| of a log lies within this (a vehicle that rests or flies
reads about g most of the time; a throw or a dive is short). An accelerometer in g reads about
1, in mg or cm/s² about 1000, in raw counts 2048–16384."""


def require_acc_unit(acc: np.ndarray, file: str) -> None:
    """One :class:`LogError` line when ``acc`` (N, 3) is not in m/s² (:data:`ACC_UNIT_RANGE`)."""
    norm = np.linalg.norm(acc, axis=1)
    norm = norm[np.isfinite(norm)]  # a non-finite sample is named by the log's own check
    if norm.size == 0:
        return
    med = float(np.median(norm))
    lo, hi = ACC_UNIT_RANGE
    if not lo <= med <= hi:
        guess = ("in g (set acc_unit = \"g\" in a CSV mapping)" if 0.3 < med < 3 else
                 "in mg, cm/s² or raw counts (a CSV mapping's acc_unit and acc_1g)"
                 if med > hi else "not an accelerometer (all near zero)")
        raise LogError(f"the median |specific force| is {med:.3g}, where a vehicle at rest or "
                       f"in flight reads about {G0} m/s²: the unit is wrong ({guess})",
                       file=file, stream="imu.acc")


SLOW_PERIODS = 2.5
"""Flight-controller logs record some streams slowly (ESC telemetry at a few Hz, GPS): gaps up to
this many nominal periods of such a stream are bridged."""


def slow_stream_policy(policy: GapPolicy, stream: str, t: np.ndarray) -> GapPolicy:
    """``policy`` with ``stream``'s gap limit raised to :data:`SLOW_PERIODS` of its median
    period ``t`` (s) when that is longer (the log records it slowly, not with holes)."""
    import dataclasses

    limit = SLOW_PERIODS * median_interval(t)
    if limit > policy.limit(stream):
        return dataclasses.replace(policy, **{stream: limit})
    return policy


def command_fraction(x: np.ndarray, lo: float | np.ndarray, hi: float | np.ndarray
                     ) -> np.ndarray:
    """Motor commands ``x`` (M, n) in the ESC protocol's units (PWM µs, DShot value, …) as
    fractions of its range ``lo``..``hi`` (scalars or (n,)): (x − lo) / (hi − lo), clipped to
    0..1 (below the minimum, a stopped or disarmed motor, is 0)."""
    return np.clip((np.asarray(x, np.float64) - lo) / (np.asarray(hi) - lo), 0.0, 1.0)


def command_range(value: Any, what: str, *, file: str, stream: str | None = None
                  ) -> tuple[float, float]:
    """The (minimum, full) of a motor-command range given as two numbers (a mapping's list, a
    header's split string); a :class:`LogError` naming ``what`` unless they are two numbers
    with full above the minimum."""
    try:
        lo, hi = (float(x) for x in value)
    except (TypeError, ValueError):
        raise LogError(f"{what} must be two numbers [minimum, full], got {value!r}", file=file,
                       stream=stream) from None
    if not hi > lo:
        raise LogError(f"{what} full ({hi:g}) must exceed its minimum ({lo:g})", file=file,
                       stream=stream)
    return lo, hi


def motor_columns(x: np.ndarray) -> int:
    """How many leading columns of output channels ``x`` (M, k) drive motors: those that share
    the first channel's minimum (its stopped value) and change during the log; servo and unused
    channels after them sit at other values. 0 when the first channel never changes."""
    x = np.asarray(x, np.float64)
    n = 0
    while n < x.shape[1] and np.nanmin(x[:, n]) == np.nanmin(x[:, 0]) and np.ptp(x[:, n]) > 0:
        n += 1
    return n


def require(cond: bool, problem: str, *, file: str, stream: str | None = None) -> None:
    """Raise a :class:`LogError` with ``problem`` unless ``cond``."""
    if not cond:
        raise LogError(problem, file=file, stream=stream)


def unit_quaternions(q: np.ndarray, *, file: str, stream: str) -> np.ndarray:
    """``q`` (N, 4) checked before any rotation is built from it: every row finite and of
    non-zero norm (a zero or NaN row is a LogError naming its index, not scipy's exception)."""
    q = np.asarray(q, dtype=np.float64)
    bad = np.flatnonzero(~np.all(np.isfinite(q), axis=1))
    if bad.size:
        raise LogError("non-finite quaternion", file=file, stream=stream, index=int(bad[0]))
    norm = np.linalg.norm(q, axis=1)
    bad = np.flatnonzero(norm < 0.5)
    if bad.size:
        raise LogError(f"quaternion of norm {norm[bad[0]]:.3g} is not a rotation", file=file,
                       stream=stream, index=int(bad[0]))
    return q


def column_block(x: np.ndarray, width: int, *, file: str, stream: str, n: int | None = None,
                 last: bool = False) -> np.ndarray:
    """Check that ``x`` is (n, ≥width) and return its first (or ``last``) ``width`` columns."""
    x = np.asarray(x)
    ok = x.ndim == 2 and x.shape[1] >= width and (n is None or x.shape[0] == n)
    require(ok, f"wrong shape {x.shape}, expected ({n if n is not None else 'N'}, {width})",
            file=file, stream=stream)
    return x[:, -width:] if last else x[:, :width]


def parquet_columns(path: Path) -> list[str]:
    """The column names of the parquet file at ``path``; one :class:`LogError` line for a file
    that is not parquet or has lost its end (parquet keeps its schema in a footer, so a cut
    file has none)."""
    import pyarrow.parquet as pq

    try:
        return list(pq.read_schema(path).names)
    except Exception:  # pyarrow's errors on a file that is no readable parquet vary
        with path.open("rb") as f:
            magic = f.read(4)
        said = ("it starts as parquet but has no footer: the file is cut off (an incomplete "
                "copy or download)" if magic == b"PAR1" else "no parquet signature")
        raise LogError(f"not a readable parquet file: {said}", file=str(path)) from None


CUT_ROW = ("the file does not end with a line break: its last row, possibly cut off (an "
           "incomplete copy or a logger stopped mid-write), dropped")
"""Repair recorded by :func:`read_csv_frame` (in ``DataFrame.attrs["repairs"]``)."""


def read_csv_frame(path: Path, skiprows: int = 0):
    """A CSV file (or a ``.parquet`` table) as a DataFrame with stripped column names (the
    header after ``skiprows`` lines); one :class:`LogError` line for a missing or malformed
    file. A CSV that does not end with a line break was cut off mid-row: its last row (a value
    in it may be cut short: ``1.2`` of ``1.25``) is dropped, and ``attrs["repairs"]`` says so."""
    import pandas as pd

    file = str(path)
    path = Path(path)
    if not path.exists():
        raise LogError("file not found", file=file)
    if path.suffix.lower() == ".parquet":
        parquet_columns(path)
        df = pd.read_parquet(path)
        df.columns = [str(c).strip() for c in df.columns]
        df.attrs["repairs"] = []
        return df
    try:
        df = pd.read_csv(path, skipinitialspace=True, skiprows=skiprows)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as e:
        raise LogError(f"malformed CSV: {e}", file=file) from None
    df.columns = [str(c).strip() for c in df.columns]
    with path.open("rb") as f:
        f.seek(0, 2)
        size = f.tell()
        f.seek(max(size - 1, 0))
        cut = size > 0 and f.read(1) not in (b"\n", b"\r")
    if cut and len(df):
        df = df.iloc[:-1]
    df.attrs["repairs"] = [CUT_ROW] if cut else []
    return df


GLITCH_MIN = 0.03
"""m: a reference position this far from the median of its neighbours (and 6 MADs of that
distance) is a motion-capture glitch."""


def drop_position_glitches(t: np.ndarray, p: np.ndarray, *, stream: str,
                           window: int = 5) -> tuple[np.ndarray, list[str]]:
    """Keep-mask (K,) of reference positions ``p`` (K, 3) m that are not isolated jumps
    (motion-capture glitches: a sample far from the median of the ``window`` around it, which
    a real vehicle cannot fly to and back), and the repair sentence."""
    from scipy.ndimage import median_filter

    med = median_filter(p, size=(window, 1), mode="nearest")
    dev = np.linalg.norm(p - med, axis=1)
    mad = float(np.median(dev)) + 1e-9
    bad = (dev > GLITCH_MIN) & (dev > 6.0 * 1.4826 * mad)
    if not bad.any():
        return ~bad, []
    return ~bad, [f"{stream}: dropped {int(bad.sum())} position glitches (up to "
                  f"{dev[bad].max():.2f} m from their neighbours' median)"]


MOCAP_GAP = 1.0
"""s: longest hold of motion capture relayed through the flight controller that is bridged by
interpolation (Indiflight's link arrives at ~16 Hz with holes of up to 0.5 s; the Crazyflie's
mocap holds for up to 0.4 s)."""


def mocap_policy(policy: GapPolicy | None) -> tuple[GapPolicy, list[str]]:
    """``policy`` with the ground-truth gap limit raised to :data:`MOCAP_GAP`, and the
    sentence that says so (none when it already allows that)."""
    import dataclasses

    policy = policy or GapPolicy()
    if policy.gt >= MOCAP_GAP:
        return policy, []
    return dataclasses.replace(policy, gt=MOCAP_GAP), [
        f"mocap holds up to {MOCAP_GAP:g} s bridged by interpolation"]


def run_edges(t: np.ndarray, limit: float) -> np.ndarray:
    """Indices (P + 1,) that cut the samples ``t`` (K,) s into the P runs without a gap above
    ``limit`` s: run k is ``t[edges[k]:edges[k + 1]]``."""
    return np.concatenate([[0], np.flatnonzero(np.diff(t) > limit) + 1, [t.size]])


def longest_run(t: np.ndarray, limit: float, *, stream: str) -> tuple[slice, list[str]]:
    """The slice of ``t`` (K,) s that is the longest run of samples without a gap above
    ``limit`` s, and the repair sentence when that drops any (a reference that loses track
    for longer has no truth there: it is cut, not interpolated)."""
    edges = run_edges(t, limit)
    if edges.size == 2:
        return slice(0, t.size), []
    k = int(np.argmax(np.diff(edges)))
    a, b = int(edges[k]), int(edges[k + 1])
    return slice(a, b), [f"{stream}: the reference stops updating for more than {limit:g} s "
                         f"({edges.size - 2} times): kept its longest continuous part, "
                         f"{t[a]:.3f}..{t[b - 1]:.3f} s"]


def held_mocap(t: np.ndarray, p: np.ndarray, held: np.ndarray) -> tuple[np.ndarray, list[str]]:
    """Rows (K,) of motion capture relayed by a flight controller that are real updates: where
    ``held`` (N, k), the values the controller holds between updates, changes
    (:func:`fresh_samples`), without position glitches (``p`` (N, 3) m,
    :func:`drop_position_glitches`), within the longest run without a hold over
    :data:`MOCAP_GAP` (:func:`longest_run`); and the repair sentences."""
    idx = fresh_samples(held)
    keep, notes = drop_position_glitches(t[idx], p[idx], stream="gt.p")
    idx = idx[keep]
    run, cut = longest_run(t[idx], MOCAP_GAP, stream="gt")
    return idx[run], notes + cut


VELOCITY_CUTOFF = 8.0
"""Hz: highest cutoff of the smoothing spline that derives a reference velocity from positions
(the frequency it passes at half the amplitude, −6 dB); slower references get a quarter of
their update rate (16 Hz relayed mocap: 4 Hz)."""


def fresh_samples(x: np.ndarray) -> np.ndarray:
    """Indices (K,) of the rows of ``x`` (N, k) that differ from the row before (the first
    included): the instants a value held between updates was updated."""
    x = np.asarray(x)
    return np.concatenate([[0], np.flatnonzero(np.any(np.diff(x, axis=0) != 0, axis=1)) + 1])


def velocity_cutoff(t: np.ndarray) -> float:
    """Hz: the spline's cutoff (half the amplitude passes) for positions at times ``t`` (K,) s: a
    quarter of their median rate, at most :data:`VELOCITY_CUTOFF`."""
    return min(VELOCITY_CUTOFF, 0.25 / median_interval(t))


def velocity_from_positions(t: np.ndarray, p: np.ndarray) -> np.ndarray:
    """World velocity (K, 3) m/s at ``t`` (K,) s from positions ``p`` (K, 3) m: the derivative of
    a cubic smoothing spline per axis with cutoff :func:`velocity_cutoff` (scipy's
    ``make_smoothing_spline``; its transfer function is 1 / (1 + λ h ω⁴) for sample spacing h,
    so λ = 1 / (h ω_c⁴) passes half the amplitude at ω_c), robust to the timing jitter of held
    mocap samples."""
    from scipy.interpolate import make_smoothing_spline

    h = float(np.mean(np.diff(t)))
    lam = 1.0 / (h * (2.0 * np.pi * velocity_cutoff(t)) ** 4)
    return np.stack([make_smoothing_spline(t, p[:, i], lam=lam).derivative()(t)
                     for i in range(3)], 1)
