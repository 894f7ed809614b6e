"""The streaming parts against offline: the input grid equals the offline resampler, and the
rollback filter applies late measurements with exactly the arithmetic of `run_filter`."""

from dataclasses import replace

import numpy as np
import pytest

from aeroio.filter.ekf import FilterConfig, run_filter
from aeroio.filter.init import from_ground_truth
from aeroio.filter.sources import gt_noisy
from aeroio.log.resample import ImuResampling, resample
from aeroio.realtime.events import ImuEvent, log_events
from aeroio.realtime.grid import InputGrid
from aeroio.realtime.rollback import RollbackFilter
from aeroio.sim.simulate import SimConfig, simulate


@pytest.fixture(scope="module")
def log():
    cfg = SimConfig(duration=6, seed=11)
    return simulate(replace(cfg, rotors=replace(cfg.rotors, drop_prob=0.0, burst_rate=0.0)))[0]


@pytest.mark.parametrize("imu", list(ImuResampling))
def test_input_grid_equals_the_offline_resampler_exactly(log, imu):
    u = resample(log, 100.0, imu)
    grid = InputGrid(100.0, 10, origin=float(u.imu.t[0]), imu=imu)
    seen = {}
    for ev in log_events(log, sensors=False):
        if isinstance(ev, ImuEvent):
            grid.add_imu(ev.t, ev.acc, ev.gyr)
        else:
            grid.add_rotor(ev.t, ev.speed)
        for k in grid.advance():
            if k >= 9 and (w := grid.window(k)) is not None:  # views: copied now
                seen[k] = (w[0].copy(), w[1].copy(), w[2].copy(), w[3])
    ks = np.array(sorted(k for k in seen if k < u.imu.t.size))
    assert ks.size > 0.9 * u.imu.t.size  # 600 points through a 64-row buffer
    k = ks[-1]
    np.testing.assert_array_equal(seen[k][0], u.imu.acc[k - 9:k + 1].astype(np.float32))
    last = {name: np.array([seen[k][i][-1] for k in ks]) for i, name in enumerate("agw")}
    np.testing.assert_array_equal(last["a"], u.imu.acc[ks].astype(np.float32))
    np.testing.assert_array_equal(last["g"], u.imu.gyr[ks].astype(np.float32))
    np.testing.assert_array_equal(last["w"], u.require_rotors().speed[ks].astype(np.float32))
    assert not any(seen[k][3] for k in ks)  # nothing held


@pytest.mark.parametrize("delay", [0.0, 0.012, 0.04])
def test_late_measurements_give_exactly_the_offline_filter(log, delay):
    cfg = FilterConfig()
    init = from_ground_truth(log, log.t0)
    meas = gt_noisy(log, 20.0, 0.1, seed=1, t_start=init.t)
    res = run_filter(log, meas, init, cfg)
    t, acc, gyr = log.imu.t, log.imu.acc, log.imu.gyr
    i0 = int(np.searchsorted(t, init.t))
    f = RollbackFilter(cfg, init.state(cfg), t[i0], acc[i0], gyr[i0], keep=0.1)
    Sig = cfg.measurement_cov(meas.Sigma)
    j, checked = 0, 0
    for i in range(i0 + 1, t.size):
        f.add_imu(t[i], acc[i], gyr[i])
        while j < meas.t.size and meas.t[j] + delay <= t[i]:
            f.apply_at(meas.t[j], meas.z[j], Sig[j])
            j += 1
            k = i - i0  # the current state must be the offline state here, to the bit
            np.testing.assert_array_equal(f.state.p, res.p[k])
            np.testing.assert_array_equal(f.state.v, res.v[k])
            np.testing.assert_array_equal(f.state.bg, res.bg[k])
            checked += 1
    assert checked > 100 and res.n_accepted > 100


def test_input_grid_grows_while_rotor_data_is_late_and_stays_exact(log):
    from aeroio.realtime.grid import RotorPolicy

    u = resample(log, 100.0)
    grid = InputGrid(100.0, 10, RotorPolicy(hold=3.0), origin=float(u.imu.t[0]))
    rot = log.require_rotors()
    late = [(t, w) for t, w in zip(rot.t, rot.speed, strict=True)]
    seen = {}
    # IMU first: 300 points wait for rotors
    for ev in log_events(log.replace(rotors=None), sensors=False):
        grid.add_imu(ev.t, ev.acc, ev.gyr)
        assert grid.advance() == [] or ev.t - u.imu.t[0] >= 3.0
        if ev.t - u.imu.t[0] > 2.5:
            break
    for t, w in late:
        grid.add_rotor(t, w)
        for k in grid.advance():
            if k >= 9 and (win := grid.window(k)) is not None:
                seen[k] = win[2][-1].copy()
    ks = sorted(k for k in seen if k < u.imu.t.size)
    assert len(ks) > 240
    np.testing.assert_array_equal([seen[k] for k in ks],
                                  u.require_rotors().speed[ks].astype(np.float32))


@pytest.mark.parametrize("imu", list(ImuResampling))
def test_a_grid_with_its_origin_given_waits_for_the_first_imu_sample(imu):
    grid = InputGrid(100.0, 10, origin=0.0, fixed_rotor=np.zeros(4), imu=imu)
    assert grid.advance() == []
    grid.add_imu(0.0, np.ones(3), np.zeros(3))
    assert grid.advance() == [0]


def test_measurements_out_of_order_around_gated_ones_give_the_offline_filter(log):
    """Network updates and GPS velocities, both with runs of outliers (rejected, then recovered
    after 3), each arriving late by its own random delay (up to 0.3 s, so out of order among
    themselves too): every arrival rolls the filter back over measurements already applied, and
    the history must end where the offline filter does, in time order, so every re-applied
    measurement has to meet the consecutive-rejection count it meets there."""
    from aeroio.filter.kinds import Kind
    from aeroio.filter.measurements import Measurements

    cfg = FilterConfig(recover_after=3)
    init = from_ground_truth(log, log.t0)
    rng = np.random.default_rng(3)

    def outliers(m, kind, every):
        z = m.z.copy()
        z[(np.arange(z.shape[0]) % every) < 4] += 3.0  # four outliers in every ``every``
        S = cfg.measurement_cov(m.Sigma) if kind == Kind.BODY_VELOCITY else m.Sigma
        return Measurements(m.t, z, S, str(kind), np.full(m.t.size, int(kind)))

    net = outliers(gt_noisy(log, 20.0, 0.1, seed=1, t_start=init.t), Kind.BODY_VELOCITY, 10)
    g = gt_noisy(log, 10.0, 0.1, seed=2, t_start=init.t + 0.013)
    g = Measurements(g.t, log.gt.at(g.t)[2] + rng.normal(0, 0.1, g.z.shape), g.Sigma, "gps")
    gps = outliers(g, Kind.GPS_VELOCITY, 9)
    t, acc, gyr = log.imu.t, log.imu.acc, log.imu.gyr
    arrivals = sorted([(m.t[k] + rng.uniform(0.0, d), m, k) for m, d in ((net, 0.08),
                      (gps, 0.3)) for k in range(m.t.size)], key=lambda x: x[0])
    arrivals = [x for x in arrivals if x[0] <= t[-1]]  # what arrives before the log ends
    came = {(id(m), k) for _, m, k in arrivals}

    def arrived(m):
        keep = np.array([(id(m), k) in came for k in range(m.t.size)])
        return Measurements(m.t[keep], m.z[keep], m.Sigma[keep], m.source, m.kind[keep])

    res = run_filter(log, Measurements.concat([arrived(net), arrived(gps)]), init, cfg)
    for kind in (Kind.BODY_VELOCITY, Kind.GPS_VELOCITY):
        st = res.of(kind)[:, 0]
        assert (st == 0).sum() > 10 and (st == 2).sum() > 3, kind  # gated and recovered
    i0 = int(np.searchsorted(t, init.t))
    f = RollbackFilter(cfg, init.state(cfg), t[i0], acc[i0], gyr[i0], keep=0.5)
    a = 0
    for i in range(i0 + 1, t.size):
        f.add_imu(t[i], acc[i], gyr[i])
        while a < len(arrivals) and arrivals[a][0] <= t[i]:
            _, m, k = arrivals[a]
            f.apply_at(m.t[k], m.z[k], m.Sigma[k], Kind(int(m.kind[k])))
            a += 1
    np.testing.assert_array_equal(f.state.p, res.p[-1])
    np.testing.assert_array_equal(f.state.v, res.v[-1])


def test_updates_at_the_newest_sample_gate_and_recover_as_offline(log):
    """A measurement stamped at the newest IMU sample (every network update) takes the short
    path (the update alone, no replay): its status, the gate counters it leaves and the state
    after it are those of the offline filter, to the bit, through runs of outliers that are
    rejected and then recovered from."""
    from aeroio.filter import kernel

    cfg = FilterConfig(recover_after=3, meas_scale=16.0, sigma_scale=(1.3, 0.8, 1.1))
    init = from_ground_truth(log, log.t0)
    meas = gt_noisy(log, 20.0, 0.1, seed=4, t_start=init.t + 0.01)
    t = log.imu.t
    meas = replace(meas, t=t[np.searchsorted(t, meas.t - 1e-9)])  # at IMU timestamps
    z = meas.z.copy()
    z[(np.arange(z.shape[0]) % 12) < 4] += 3.0  # four outliers in every twelve
    Sig = cfg.measurement_cov(meas.Sigma)
    res = run_filter(log, replace(meas, z=z), init, cfg)
    st_off = res.of(0)[:, 0]
    assert (st_off == kernel.STATUS_GATED).sum() > 10
    assert (st_off == kernel.STATUS_RECOVERED).sum() > 3
    acc, gyr = log.imu.acc, log.imu.gyr
    i0 = int(np.searchsorted(t, init.t))
    f = RollbackFilter(cfg, init.state(cfg), t[i0], acc[i0], gyr[i0], keep=0.1)
    calls = []
    short = kernel.update_record

    def spy(*a):
        calls.append(1)
        return short(*a)

    kernel.update_record = spy
    try:
        j, st = 0, []
        for i in range(i0 + 1, t.size):
            f.add_imu(t[i], acc[i], gyr[i])
            while j < meas.t.size and meas.t[j] <= t[i]:
                st.append(int(f.apply_at(meas.t[j], z[j], Sig[j])))
                j += 1
                np.testing.assert_array_equal(f.state.v, res.v[i - i0])
                np.testing.assert_array_equal(f.state.P, f._P[f._n - 1])  # the record too
    finally:
        kernel.update_record = short
    assert len(calls) == len(st) == st_off.size  # every one took the short path
    np.testing.assert_array_equal(st, st_off)
    np.testing.assert_array_equal(f.state.p, res.p[-1])
