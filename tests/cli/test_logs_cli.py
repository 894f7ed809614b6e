import subprocess
import sys

import numpy as np
import pytest

from aeroio.cli import main
from aeroio.log.native import read_native, write_native
from tests.conftest import analytic_log, manual_flight


def test_inspect_and_convert(tmp_path, capsys):
    src = write_native(analytic_log(duration=5.0), tmp_path / "a.h5")
    assert main(["inspect", str(src)]) == 0
    out = capsys.readouterr().out
    assert "checks          pass" in out and "imu    rate" in out and "200.0 Hz" in out
    assert main(["convert", str(src), "-o", str(tmp_path / "b.h5")]) == 0
    np.testing.assert_array_equal(read_native(tmp_path / "b.h5").imu.acc,
                                  read_native(src).imu.acc)


def test_convert_refuses_to_overwrite_input(tmp_path, capsys):
    src = write_native(analytic_log(duration=2.0), tmp_path / "a.h5")
    before = src.read_bytes()
    assert main(["convert", str(src), "-o", str(src)]) == 2
    assert "overwrite the input" in capsys.readouterr().err
    assert src.read_bytes() == before


def test_bad_input_exits_2_with_one_line_no_traceback(tmp_path):
    bad = tmp_path / "broken.h5"
    bad.write_bytes(b"\x89HDF\r\n\x1a\n garbage")
    r = subprocess.run([sys.executable, "-m", "aeroio.cli", "inspect", str(bad)],
                       capture_output=True, text=True, check=False)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(bad) in lines[0] and "Traceback" not in r.stderr


def test_unknown_option_is_usage_error(capsys):
    assert main(["inspect", "--bogus"]) == 2


def test_inspect_exits_1_when_a_convention_check_fails(tmp_path, capsys):
    """A log whose accelerometer was flipped (z down) passes reading but fails the checks:
    inspect says FAIL and exits 1, so scripts notice."""
    from aeroio.log.native import write_native
    from aeroio.log.types import Imu
    from tests.conftest import analytic_log

    log = analytic_log(duration=6.0)
    flipped = log.replace(imu=Imu(log.imu.t, -log.imu.acc, log.imu.gyr))
    path = write_native(flipped, tmp_path / "flip.h5")
    assert main(["inspect", str(path)]) == 1
    assert "FAIL" in capsys.readouterr().out
    good = write_native(log, tmp_path / "good.h5")
    assert main(["inspect", str(good)]) == 0


@pytest.mark.parametrize("name", ["flight.native", "flight"])
def test_convert_to_any_file_name_reads_back_without_format(tmp_path, sim_files, name):
    from aeroio.readers import detect_format, read_log

    out = tmp_path / name
    assert main(["convert", str(sim_files / "f0.h5"), "-o", str(out)]) == 0
    assert detect_format(out) == "native"
    a, b = read_log(sim_files / "f0.h5"), read_log(out)
    np.testing.assert_array_equal(a.imu.acc, b.imu.acc)


def test_convert_into_a_folder_writes_the_logs_name_there(tmp_path, sim_files, capsys):
    from aeroio.readers import read_log

    assert main(["convert", str(sim_files / "f0.h5"), "-o", str(tmp_path)]) == 0
    a = read_log(sim_files / "f0.h5")
    b = read_log(tmp_path / f"{a.name}.h5")
    np.testing.assert_array_equal(a.imu.gyr, b.imu.gyr)
    np.testing.assert_array_equal(a.rotors.speed, b.rotors.speed)
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"{a.name}.h5"]  # no temporary left


def test_fit_aero_prints_units_and_marks_terms_at_their_bound(tmp_path, sim_files, capsys):
    assert main(["fit-aero", str(sim_files / "f0.h5"), str(sim_files / "f1.h5")]) == 0
    out = capsys.readouterr().out
    assert "s/rad²" in out and "m/rad²" in out and "R²" in out
    rows = [line for line in out.splitlines() if line.strip()[:2] in ("x ", "y ", "z ")]
    assert len(rows) == 3
    assert ("0*" in out) == ("held at its bound" in out)


def test_no_command_offers_a_doubled_negative_flag():
    """typer makes ``--no-X`` of a flag named ``no_X`` unless it is given one name: every
    command's help is free of ``--no-no-``."""
    import typer.main

    from aeroio.cli.app import app

    click_app = typer.main.get_command(app)
    for name, cmd in click_app.commands.items():
        for param in cmd.params:
            names = [*getattr(param, "opts", []), *getattr(param, "secondary_opts", [])]
            assert not any(n.startswith("--no-no-") for n in names), (name, names)


@pytest.mark.parametrize(("latency", "says"), [
    (0.04, r"the rotor telemetry lags the IMU \(thrust fit\); a model trained with rotor_delay = "
           r"0\.0[345]\d? s takes it out \(aeroio adapt --rotor-delay 0\.0[345]\d?; keep it "
           r"where the held-back error drops\)$"),
    (-0.02, r"the IMU lags the rotor telemetry \(thrust fit; an IMU filter's delay"),
    (0.0, r"nothing to take out$|the IMU lags the rotor telemetry"),
])
def test_inspect_measures_how_late_the_rotor_telemetry_is(tmp_path, capsys, latency, says):
    """The simulator's telemetry latency comes back on inspect's rotor line (within the 8 ms of
    the fit's own test), with the model option that takes it out when it is worth one (a
    100 Hz grid step or more)."""
    import re

    src = write_native(manual_flight(latency), tmp_path / "a.h5")
    assert main(["inspect", str(src)]) == 0
    line = [x for x in capsys.readouterr().out.splitlines() if "rotor latency" in x]
    assert len(line) == 1, line
    m = re.fullmatch(r"  rotor latency   (\d+\.\d) ms: (.*)", line[0])
    assert m and re.search(says, m[2]), line
    signed = float(m[1]) * (-1 if "the IMU lags" in m[2] else 1) / 1e3
    assert signed == pytest.approx(latency, abs=0.008)


def test_inspect_says_when_the_rotor_latency_cannot_be_measured():
    from aeroio.cli.logs import latency_line

    assert "not measured (the log is under 5 s)" in latency_line(manual_flight(0.04, duration=4.0))
    log = manual_flight(0.04)
    flat = log.replace(rotors=type(log.rotors)(log.rotors.t, np.full_like(log.rotors.speed,
                                                                          800.0)))
    assert "not resolved (the residual of the thrust's fit to the accelerometer is flat" in \
        latency_line(flat)
