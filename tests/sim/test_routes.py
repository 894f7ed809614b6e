"""Logged routes: extracted from a flight's ground truth, flown again as a reference that is
consistent (v = ṗ, a = v̇), scaled in time, capped in acceleration, turned about z."""

import dataclasses

import numpy as np
import pytest

from aeroio.errors import AeroioError
from aeroio.sim.routes import (
    RATE,
    extract_routes,
    load_routes,
    route_of,
    route_reference,
    save_routes,
)
from aeroio.sim.simulate import SimConfig, simulate
from aeroio.sim.trajectories import TrajectoryConfig

SIM_RATE = 500.0


def _circle_route(radius=3.0, speed=2.0, duration=40.0):
    """(n, 4) a circle flown at ``speed`` with the heading along the velocity."""
    tau = np.arange(0, duration, 1 / RATE)
    w = speed / radius
    p = np.column_stack([radius * np.cos(w * tau), radius * np.sin(w * tau),
                         0.3 * np.sin(0.5 * tau)])
    return np.column_stack([p, w * tau + np.pi / 2])


def _fly(route, top_speed, max_accel=None, duration=30.0, seed=0):
    t = np.arange(0, duration, 1 / SIM_RATE)
    return t, route_reference(t, route, top_speed, max_accel, 2.0, np.random.default_rng(seed))


def test_a_route_is_flown_consistently_at_the_asked_speed():
    t, ref = _fly(_circle_route(), top_speed=4.0)  # twice the route's own pace
    p, v, a = ref[:, 0:3], ref[:, 3:6], ref[:, 6:9]
    inner = slice(10, -10)
    assert np.allclose(np.gradient(p, t, axis=0)[inner], v[inner], atol=2e-3)
    assert np.allclose(np.gradient(v, t, axis=0)[inner], a[inner], atol=2e-2)
    speed = np.linalg.norm(v[:, :2], axis=1)
    assert speed[0] == 0.0 and np.linalg.norm(a[0]) < 1e-6  # from rest, no acceleration step
    assert speed[t > 10].max() == pytest.approx(4.0, rel=0.01)
    # turned as a whole: the radius about the circle's centre and the heading's relation to the
    # velocity (here along it) are kept; the yaw rate is the heading's derivative
    r = np.linalg.norm(p[t > 10, :2], axis=1)  # the route's centre, the origin, stays
    assert np.allclose(r, 3.0, atol=0.05)
    d = np.arctan2(v[t > 10, 1], v[t > 10, 0]) - ref[t > 10, 9]
    assert np.abs(np.angle(np.exp(1j * d))).max() < 0.02
    assert np.allclose(np.gradient(ref[:, 9], t)[inner], ref[inner, 10], atol=2e-3)


def test_the_acceleration_envelope_slows_a_route_down():
    route = _circle_route()  # 2 m/s on 3 m: 1.33 m/s²; at 6 m/s it would need 12 m/s²
    t, ref = _fly(route, top_speed=6.0, max_accel=3.0)
    a = np.linalg.norm(ref[t > 6, 6:9], axis=1)
    assert np.percentile(a, 99.5) <= 3.0 * 1.02
    assert np.linalg.norm(ref[:, 3:6], axis=1).max() == pytest.approx(2 * np.sqrt(3 / 1.33),
                                                                       rel=0.05)


def test_a_short_route_ends_in_a_smooth_hover():
    t, ref = _fly(_circle_route(duration=8.0), top_speed=2.0, duration=30.0)
    assert np.linalg.norm(ref[t > 25, 3:6], axis=1).max() < 1e-3
    assert np.linalg.norm(ref[:, 6:9], axis=1).max() < 3.0  # no step into the hover
    with pytest.raises(AeroioError, match="must move"):
        _fly(np.zeros((200, 4)), top_speed=2.0)


def test_routes_come_from_the_ground_truth_and_round_trip(tmp_path):
    log, _ = simulate(SimConfig(platform="dido", duration=20.0, seed=3,
                                trajectory=TrajectoryConfig(kind="eight", max_speed=2.0)))
    (route,) = extract_routes([log])
    assert route.shape[1] == 4
    assert route.shape[0] == pytest.approx((log.gt.t[-1] - log.gt.t[0]) * RATE, abs=2)
    p = np.array([np.interp(np.arange(route.shape[0]) / RATE + log.gt.t[0], log.gt.t,
                            log.gt.p[:, k]) for k in range(3)]).T
    assert np.abs(route[:, :3] - p).max() < 0.05  # low-passed at 2 Hz
    path = save_routes(tmp_path / "r.routes.npz", [route, route[:100]])
    back = load_routes(str(path))
    assert len(back) == 2 and np.array_equal(back[0], route)
    assert np.array_equal(route_of(f"{path}#1"), route[:100])
    for spec, msg in ((f"{path}#2", "has 2 routes"), (str(path), "expected FILE"),
                      (f"{tmp_path / 'none.npz'}#0", "not a routes file")):
        with pytest.raises(AeroioError, match=msg):
            route_of(spec)


def test_a_platform_with_routes_flies_them_in_its_data_sets(tmp_path):
    from aeroio.sim.dataset import DatasetConfig, flight_configs
    from aeroio.sim.identify import fit_platform
    from aeroio.sim.platform import PlatformModel

    log, _ = simulate(SimConfig(platform="dido", duration=30.0, seed=3,
                                trajectory=TrajectoryConfig(kind="eight", max_speed=2.0)))
    routes = save_routes(tmp_path / "q.routes.npz", extract_routes([log]))
    m = fit_platform([log], base="dido")
    m = dataclasses.replace(m, randomise=dataclasses.replace(m.randomise, routes=str(routes)))
    (tmp_path / "sub").mkdir()
    path = m.save(tmp_path / "sub" / "q.toml")
    assert 'routes = "../q.routes.npz"' in path.read_text()  # relative to the file
    back = PlatformModel.load(path)
    assert back.randomise.routes == str(routes.resolve())
    cfg = DatasetConfig(n_flights=40, duration=10.0, seed=2, platforms=(str(path),))
    flights = [s for _, s in flight_configs(cfg)]
    logged = [s for s in flights if s.trajectory.kind == "logged"]
    assert 12 <= len(logged) <= 28  # half of them, as replay = 0.5 says
    assert all(s.trajectory.route == f"{routes.resolve()}#0" for s in logged)
    long = dataclasses.replace(cfg, duration=300.0)  # longer than the 30 s route takes
    for _, sim in flight_configs(long):
        if sim.trajectory.kind == "logged":
            assert 8.0 < sim.duration < 300.0  # the route, take-off and landing
        else:
            assert sim.duration == 300.0
    flown, _ = simulate(logged[0])
    assert flown.name.endswith(f"logged-s{logged[0].seed}")
    assert np.linalg.norm(flown.gt.v, axis=1).max() > 0.5
    none = dataclasses.replace(back, randomise=dataclasses.replace(back.randomise, replay=0.0))
    cfg0 = dataclasses.replace(cfg, platforms=(str(none.save(tmp_path / "n.toml")),))
    assert not any(s.trajectory.kind == "logged" for _, s in flight_configs(cfg0))
    (tmp_path / "q.routes.npz").unlink()
    with pytest.raises(AeroioError, match=r"routes file .* not found"):
        PlatformModel.load(path)
