import json
import socket
import threading
import time

import numpy as np
import onnx
import pytest

from aeroio.cli import main
from aeroio.errors import AeroioError
from aeroio.filter.ekf import FilterConfig
from aeroio.filter.init import from_ground_truth
from aeroio.realtime.backends import OnnxBackend, TorchBackend, load_backend
from aeroio.realtime.events import replay_log
from aeroio.realtime.export import export_onnx, input_dims
from aeroio.realtime.odometry import Odometry
from aeroio.realtime.udp import LineSource, UdpJsonSink, UdpJsonSource, parse_message, serve
from aeroio.sim.simulate import SimConfig, simulate
from aeroio.sim.trajectories import TrajectoryConfig


@pytest.fixture(scope="module")
def onnx_model(tmp_path_factory, checkpoints):
    return export_onnx(checkpoints["aiio"], tmp_path_factory.mktemp("onnx") / "m.onnx")


def test_exported_graph_keeps_a_dynamic_batch_axis(onnx_model):
    dims = input_dims(onnx_model)
    assert dims["acc"][1:] == [100, 3] and dims["rotor"][1:] == [100, 4]
    assert isinstance(dims["acc"][0], str)  # symbolic, not specialised to the example's 2


@pytest.mark.parametrize("batch", [1, 7])
def test_onnxruntime_agrees_with_torch(onnx_model, checkpoints, batch):
    tb, ob = TorchBackend.from_checkpoint(checkpoints["aiio"]), OnnxBackend(onnx_model)
    rng = np.random.default_rng(batch)
    x = [rng.normal(size=(batch, 100, 3)), rng.normal(size=(batch, 100, 3)),
         1200 + 400 * rng.random((batch, 100, 4)), rng.normal(size=(batch, 100, 4))]
    x = [a.astype(np.float32) for a in x]
    (m1, s1), (m2, s2) = tb.predict(*x), ob.predict(*x)
    assert m2.shape == (batch, 3)
    assert np.abs(m1 - m2).max() < 1e-5 and np.abs(np.log(s1) - np.log(s2)).max() < 1e-5
    assert ob.cfg == tb.cfg  # the model configuration travels inside the ONNX file


def test_onnx_backend_in_the_streaming_filter(onnx_model, checkpoints):
    log, _ = simulate(SimConfig(trajectory=TrajectoryConfig(kind="eight"), duration=6, seed=1))
    runs = []
    for be in (load_backend(checkpoints["aiio"]), load_backend(onnx_model)):
        odo = Odometry(be, FilterConfig(), init=from_ground_truth(log, log.t0))
        runs.append(np.array([s.p for s in replay_log(odo, log)]))
    assert np.abs(runs[0] - runs[1]).max() < 1e-4


def test_bad_onnx_files(tmp_path):
    with pytest.raises(AeroioError, match="not found"):
        OnnxBackend(tmp_path / "x.onnx")
    (tmp_path / "y.onnx").write_bytes(b"garbage")
    with pytest.raises(AeroioError, match="not a readable ONNX"):
        OnnxBackend(tmp_path / "y.onnx")


def test_export_cli(tmp_path, checkpoints, capsys):
    assert main(["export", str(checkpoints["aiio"]), "-o", str(tmp_path / "m.onnx")]) == 0
    out = capsys.readouterr().out
    assert "max |torch − onnxruntime|" in out and (tmp_path / "m.onnx").exists()


def test_live_udp_round_trip_on_loopback(checkpoints):
    log, _ = simulate(SimConfig(trajectory=TrajectoryConfig(kind="manual", level="low"),
                                duration=4, seed=2))
    src = UdpJsonSource("127.0.0.1", 0, timeout=5.0)
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(5.0)
    sink = UdpJsonSink(*rx.getsockname())
    lines = [json.dumps({"type": "rotor", "t": float(t), "rad_s": w.tolist()})
             for t, w in zip(log.rotors.t, log.rotors.speed, strict=True)]
    lines += [json.dumps({"type": "imu", "t": float(t), "acc": a.tolist(), "gyr": g.tolist()})
              for t, a, g in zip(log.imu.t, log.imu.acc, log.imu.gyr, strict=True)]
    order = np.argsort([json.loads(x)["t"] for x in lines], kind="stable")

    def send():
        tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for n, i in enumerate(order):
            tx.sendto((lines[i] + "\n").encode(), src.address)
            if n % 20 == 0:
                time.sleep(0.002)  # paced like a sensor stream (~10 kHz messages at most)
        tx.sendto(b'{"type": "end"}\n', src.address)
        tx.close()

    got = []

    def receive():
        while True:
            try:
                got.append(json.loads(rx.recvfrom(65536)[0]))
            except TimeoutError:
                return

    threads = [threading.Thread(target=send), threading.Thread(target=receive)]
    odo = Odometry(load_backend(checkpoints["aiio"]), FilterConfig(), init="static")
    threads[1].start()
    threads[0].start()
    stats = serve(odo, src, sink)
    n = stats.imu
    threads[0].join()
    rx.settimeout(0.5)
    threads[1].join()
    src.close(), sink.close(), rx.close()
    assert n == log.imu.t.size  # nothing lost on loopback with a paced sender
    assert stats.ended_by == "end message" and stats.malformed == stats.rejected == 0
    assert len(got) == n - 200  # one state per IMU sample after the 1 s static alignment
    assert {"t", "p", "q", "v", "flags"} <= set(got[-1])
    assert np.all(np.isfinite(got[-1]["p"]))


def test_malformed_live_message():
    with pytest.raises(AeroioError, match="bad live message"):
        parse_message('{"type": "imu", "t": 1.0, "acc": [1, 2]}')
    assert parse_message('{"type": "rotor", "t": 1.0, "rpm": [60, 60, 60, 60]}').speed[0] == \
        pytest.approx(2 * np.pi)


def test_sensor_messages_parse_into_their_events_and_bad_ones_are_named():
    from aeroio.realtime.events import BaroEvent, GpsEvent, MagEvent

    g = parse_message('{"type": "gps", "t": 2.0, "p": [1, 2, 3], "v": [0.5, 0, -0.1]}')
    assert isinstance(g, GpsEvent) and g.t == 2.0
    np.testing.assert_array_equal(g.p, [1, 2, 3])
    np.testing.assert_array_equal(g.v, [0.5, 0, -0.1])
    b = parse_message('{"type": "baro", "t": 2.1, "height": 131.5}')
    assert isinstance(b, BaroEvent) and b.height == 131.5
    m = parse_message('{"type": "mag", "t": 2.2, "field": [20, -3, -44]}')
    assert isinstance(m, MagEvent) and m.field[2] == -44
    for bad in ('{"type": "gps", "t": 2.0, "p": [1, 2], "v": [0, 0, 0]}',
                '{"type": "baro", "t": 2.0, "height": true}',
                '{"type": "mag", "t": 2.0, "field": [1, 2, NaN]}',
                '{"type": "baro", "t": 2.0}'):
        with pytest.raises(AeroioError, match="bad live message"):
            parse_message(bad)


def test_replay_cli(tmp_path, checkpoints, capsys):
    from aeroio.log.native import write_native

    log, _ = simulate(SimConfig(trajectory=TrajectoryConfig(kind="circle"), duration=3, seed=1))
    path = write_native(log, tmp_path / "f.h5")
    assert main(["replay", str(path), "-m", str(checkpoints["aiio"]), "-o",
                 str(tmp_path / "s.tum"), "--mcap", str(tmp_path / "bag")]) == 0
    out = capsys.readouterr().out
    assert "network updates" in out and "ATE" in out and "MCAP for Foxglove" in out
    rows = np.loadtxt(tmp_path / "s.tum")
    assert rows.shape[1] == 8 and rows.shape[0] > 500
    # the streamed estimate in the bag is the one in the TUM file
    from rosbags.highlevel import AnyReader

    from aeroio.readers.rosbag import typestore

    with AnyReader([tmp_path / "bag"], default_typestore=typestore(ros1=False)) as r:
        conns = [c for c in r.connections if c.topic == "/aeroio/odometry"]
        poses = [r.deserialize(raw, c.msgtype).pose.pose.position
                 for c, _, raw in r.messages(connections=conns)]
    np.testing.assert_allclose([[q.x, q.y, q.z] for q in poses], rows[:, 1:4], atol=1e-9)
    t0 = time.perf_counter()
    short = write_native(log.crop(0, 1.0), tmp_path / "g.h5")
    assert main(["replay", str(short), "-m", str(checkpoints["aiio"]), "--realtime",
                 "--speed", "2"]) == 0
    assert time.perf_counter() - t0 >= 0.45  # 1 s of flight at twice wall-clock speed


def test_replay_takes_the_model_run_recommends_and_refuses_commands_for_a_speed_model(
        tmp_path, checkpoints, capsys):
    from aeroio.log.native import write_native
    from aeroio.log.types import Rotors

    log, _ = simulate(SimConfig(trajectory=TrajectoryConfig(kind="circle"), duration=3, seed=1))
    path = write_native(log, tmp_path / "f.h5")
    assert main(["replay", str(path)]) == 0
    assert capsys.readouterr().out.startswith("model: aiio-sim (recommended for this log")
    cmd = log.replace(rotors=Rotors(log.rotors.t, log.rotors.speed / 3400.0, command=True))
    path = write_native(cmd, tmp_path / "cmd.h5")
    assert main(["replay", str(path), "-m", str(checkpoints["aiio"])]) == 2
    err = capsys.readouterr().err
    assert "takes rotor speeds and the stream has motor commands" in err and err.count("\n") == 1


def test_a_live_stream_survives_bad_packets_and_counts_them(checkpoints):
    log, _ = simulate(SimConfig(trajectory=TrajectoryConfig(kind="manual", level="low"),
                                duration=3, seed=2))
    imu = [json.dumps({"type": "imu", "t": float(t), "acc": a.tolist(), "gyr": g.tolist()})
           for t, a, g in zip(log.imu.t, log.imu.acc, log.imu.gyr, strict=True)]
    rot = [json.dumps({"type": "rotor", "t": float(t), "rad_s": w.tolist()})
           for t, w in zip(log.rotors.t, log.rotors.speed, strict=True)]
    lines = sorted(imu + rot, key=lambda x: json.loads(x)["t"])
    k = len(lines) // 2
    bad = ["{not json", '{"type": "imu", "t": 1.0, "acc": [1, 2]}',
           imu[10],  # an old IMU sample, out of order
           json.dumps({"type": "rotor", "t": float(log.imu.t[400]), "rad_s": [1.0, 2.0, 3.0]}),
           json.dumps({"type": "rotor", "t": float(log.imu.t[400]), "rad_s": [5e5] * 4})]
    # a 0.3 s hole in the IMU stream after the static alignment
    hole = [x for x in lines[k:] if not (json.loads(x)["type"] == "imu"
                                         and 2.0 < json.loads(x)["t"] < 2.3)]
    src = LineSource(lines[:k] + bad + hole + ['{"type": "end"}', imu[-1]])
    odo = Odometry(load_backend(checkpoints["aiio"]), FilterConfig(), init="static")
    stats = serve(odo, src)
    assert stats.malformed == 2 and stats.rejected == 3 and stats.ended_by == "end message"
    assert "bad live message" in stats.first_problem
    h = odo.state().health
    assert h.imu_gaps == 1 and np.all(np.isfinite(odo.state().p))
    assert stats.imu == sum(1 for x in lines if json.loads(x)["type"] == "imu") - sum(
        1 for x in imu if 2.0 < json.loads(x)["t"] < 2.3)
    assert "refused" in stats.summary()


def test_a_burst_larger_than_the_socket_buffer_is_not_lost(checkpoints):
    """12 000 IMU datagrams (about 1 MB, beyond the kernel's receive buffer) from another
    process, then "end": the receiver thread drains the socket while the odometry lags behind by
    up to the whole burst, so every sample and the end message arrive. The sender goes on in
    chunks of 200 once the receiver thread has taken the previous chunk off the socket (never on
    a clock): on a loaded machine it waits instead of overflowing the kernel's buffer, which no
    program could prevent."""
    import subprocess
    import sys
    import threading

    odo = Odometry(load_backend(checkpoints["aiio"]), FilterConfig(), init="static")
    src = UdpJsonSource("127.0.0.1", 0, timeout=60.0)
    n, chunk = 12_000, 200
    sender = subprocess.Popen([sys.executable, "-c", f"""
import json, socket, sys
tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
for i in range({n}):
    if i and i % {chunk} == 0:
        sys.stdin.readline()  # the receiver has drained the previous chunk
    m = {{"type": "imu", "t": 0.005 * i, "acc": [0.0, 0.0, 9.81], "gyr": [0.0, 0.0, 0.0]}}
    tx.sendto((json.dumps(m) + "\\n").encode(), {tuple(src.address)!r})
tx.sendto(b'{{"type": "end"}}\\n', {tuple(src.address)!r})
"""], stdin=subprocess.PIPE, text=True)
    done = threading.Event()

    def release() -> None:  # lets the sender go on once a chunk is off the socket
        for k in range(1, n // chunk):
            while src.stats.datagrams < k * chunk and not done.is_set():
                done.wait(0.001)
            if done.is_set():
                return
            sender.stdin.write("go\n")
            sender.stdin.flush()

    watcher = threading.Thread(target=release, daemon=True)
    watcher.start()
    stats = serve(odo, src)
    done.set()
    sender.wait(timeout=60)
    src.close()
    assert stats.ended_by == "end message"
    assert stats.imu == n, stats.summary()


def test_a_checkpoint_is_exported_once_and_kept_by_its_content(tmp_path, checkpoints,
                                                                 monkeypatch):
    import shutil

    from aeroio.realtime.export import cache_dir, cached_export

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    first = cached_export(checkpoints["aiio"])
    assert first.parent == cache_dir() == tmp_path / "cache" / "aeroio" / "onnx"
    stamp = first.stat().st_mtime_ns
    assert cached_export(checkpoints["aiio"]) == first and first.stat().st_mtime_ns == stamp
    copy = tmp_path / "copy.pt"  # the same content under another name: the same export
    shutil.copy(checkpoints["aiio"], copy)
    assert cached_export(copy) == first and len(list(cache_dir().glob("*.onnx"))) == 1
    assert isinstance(load_backend(first), OnnxBackend)
    assert isinstance(load_backend(copy), TorchBackend)


def test_the_default_model_ships_with_its_export(tmp_path, monkeypatch):
    """Live sessions of the default model need no export on first use: the shipped export
    holds exactly its weights (re-made by `python -m aeroio.realtime.export aiio-sim` whenever
    aiio-sim is retrained) and agrees with torch."""
    from aeroio.models.shipped import shipped_checkpoint
    from aeroio.realtime.export import cached_export, max_abs_difference, shipped_export

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    ck = shipped_checkpoint()
    path = shipped_export(ck)
    assert path is not None and path == ck.with_suffix(".onnx")
    assert cached_export(ck) == path and not (tmp_path / "cache").exists()
    assert max_abs_difference(ck, path) < 1e-4
    other = tmp_path / "aiio-sim.pt"  # other weights under the same name: not that export
    other.write_bytes(ck.read_bytes() + b"\0")
    assert shipped_export(other) is None


@pytest.mark.parametrize("kind, how", [("aiio", "compact"), ("airio", "torch.onnx"),
                                       ("imo", "torch.onnx")])
def test_export_writes_each_network_as_its_graph_says(tmp_path, checkpoints, kind, how):
    path = export_onnx(checkpoints[kind], tmp_path / f"{kind}.onnx")
    meta = {p.key: p.value for p in onnx.load(str(path)).metadata_props}
    assert meta["aeroio_graph"] == how and meta["aeroio_rotor_collective"] in ("true", "false", "")
    tb, ob = TorchBackend.from_checkpoint(checkpoints[kind]), OnnxBackend(path)
    rng = np.random.default_rng(3)
    x = [rng.normal(size=(3, tb.cfg.window, 3)), rng.normal(size=(3, tb.cfg.window, 3)),
         1200 + 400 * rng.random((3, tb.cfg.window, tb.cfg.n_motors)),
         rng.normal(size=(3, tb.cfg.window, 4))]
    x = [a.astype(np.float32) for a in x]
    x[3] /= np.linalg.norm(x[3], axis=-1, keepdims=True)
    (m1, s1), (m2, s2) = tb.predict(*x), ob.predict(*x)
    np.testing.assert_allclose(m2, m1, atol=1e-5, rtol=1e-5)
    np.testing.assert_allclose(np.log(s2), np.log(s1), atol=1e-5)
