"""MAVLink on the vehicle (issue: MAVLink in, odometry back): a simulated flight streamed in
real time by this process, as an autopilot would (HIGHRES_IMU FRD plus ESC_STATUS for PX4 or
ESC_TELEMETRY_1_TO_4 for ArduPilot, at the log's rates), into ``aeroio live --mavlink`` running
in a process of its own. Targets: the ODOMETRY positions (NED → ENU, or FRD → aeroio's frame for
ArduPilot) equal ``aeroio run --init static`` within 1 cm RMS; at least 95 % of the expected
updates come back; from the IMU message that completes an update to its ODOMETRY arriving back,
p50 ≤ 2 ms."""

from __future__ import annotations

import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def _one(path: Path, log, stack: str, res, expected: int) -> dict:
    from aeroio.geometry import FRD_TO_FLU, NED_TO_ENU
    from aeroio.realtime.mavlink.encode import autopilot_messages
    from aeroio.realtime.mavlink.link import open_link, stream_log
    from aeroio.realtime.mavlink.options import Stack

    live = subprocess.Popen([sys.executable, "-m", "aeroio", "live", "--mavlink",
                             "udpin:127.0.0.1:0", "--timeout", "2"], stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True)
    assert live.stdout is not None
    first = live.stdout.readline()
    found = re.search(r"MAVLink on ([\d.]+:\d+)", first)
    ready = live.stdout.readline()  # the model is loaded and warm: start streaming now
    if not found or "rotor input" not in ready:
        live.kill()
        raise RuntimeError(f"aeroio live did not start: {first!r} {ready!r}")
    sent_at: dict[int, float] = {}

    def stamped():
        for t, m in autopilot_messages(log, Stack(stack)):
            if m.get_type() == "HIGHRES_IMU":
                sent_at[m.time_usec] = time.time()  # sent right after this yield
            yield t, m

    got: list = []
    tx = open_link(f"udpout:{found[1]}", "bench")
    stream_log(tx, stamped(), 1.0, on_odometry=lambda m, arrival: got.append((m, arrival)),
               linger=1.0)
    tx.close()
    summary = live.communicate(timeout=30)[0].strip().splitlines()
    M = FRD_TO_FLU if stack == "ardupilot" else NED_TO_ENU
    at = {round(t * 1e6): i for i, t in enumerate(res.t)}
    p = np.array([M @ [m.x, m.y, m.z] for m, _ in got])
    d = p - res.p[[at[m.time_usec] for m, _ in got]]
    lat = np.array([arrival - sent_at[m.time_usec] for m, arrival in got]) * 1e3
    return {"stack": stack, "rms_cm": float(np.sqrt(np.mean(np.sum(d**2, axis=1)))) * 100,
            "back": len(got) / expected, "p50_ms": float(np.percentile(lat, 50)),
            "p99_ms": float(np.percentile(lat, 99)),
            "live": next((x for x in summary if "MAVLink messages" in x), "")}


def run() -> dict:
    from aeroio.filter.pipeline import OdometryOptions, run_odometry
    from aeroio.filter.settings import filter_config
    from aeroio.log.native import write_native
    from aeroio.models.inference import Predictor
    from aeroio.models.shipped import shipped_checkpoint
    from aeroio.sim.simulate import SimConfig, simulate
    from aeroio.sim.trajectories import TrajectoryConfig

    # a flight that starts still, as the live side's static alignment needs
    cfg = SimConfig(trajectory=TrajectoryConfig(kind="manual", level="low"), duration=20.0,
                    seed=11)
    log = simulate(cfg)[0]
    path = Path(tempfile.mkdtemp()) / "flight.h5"
    write_native(log, path)
    ck = shipped_checkpoint()
    res, meas = run_odometry(log, OdometryOptions(init="static"), filter_config(ck),
                             Predictor.from_checkpoint(str(ck)))
    out = {}
    print("MAVLink: a 20 s simulated flight in real time into `aeroio live --mavlink` (its own "
          "process) against `aeroio run --init static`")
    for stack in ("px4", "ardupilot"):
        r = _one(path, log, stack, res, len(meas.t))
        out[stack] = r
        ok = r["rms_cm"] <= 1.0 and r["back"] >= 0.95 and r["p50_ms"] <= 2.0
        print(f"  {stack:9s} position vs run {r['rms_cm']:.2f} cm RMS (≤ 1), updates back "
              f"{100 * r['back']:.1f} % (≥ 95), IMU → ODOMETRY p50 {r['p50_ms']:.2f} ms (≤ 2) "
              f"p99 {r['p99_ms']:.2f} ms  {'met' if ok else 'NOT met'}")
        print(f"            live: {r['live']}")
    return out


if __name__ == "__main__":
    run()
