def test_demo_runs_end_to_end(tmp_path, capsys):
    from aeroio.cli import main

    assert main(["demo", "-o", str(tmp_path), "--duration", "12"]) == 0
    out = capsys.readouterr().out
    assert "AI-IO EKF" in out and "IMU preintegration" in out and "Average" in out
    assert (tmp_path / "report.html").exists() and (tmp_path / "flight.h5").exists()
    assert len(list(tmp_path.glob("*.png"))) >= 4
