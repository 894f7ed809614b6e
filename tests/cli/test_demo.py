def test_demo_runs_end_to_end(tmp_path, capsys):
    from aeroio.cli import main

    assert main(["demo", "-o", str(tmp_path), "--duration", "12"]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    ekf = next(x for x in lines if x.startswith("AI-IO EKF"))
    # methods are rows with four numbers each, and every line fits a terminal
    assert len([float(c.rstrip("*")) for c in ekf.split()[2:]]) == 4
    assert "IMU preintegration" in out
    assert max(len(x) for x in lines if "/" not in x) <= 80
    assert (tmp_path / "report.html").exists() and (tmp_path / "flight.h5").exists()
    assert len(list(tmp_path.glob("*.png"))) >= 4
