"""The benchmark runner's own command line (the benchmarks themselves are run by hand)."""

from bench.__main__ import BENCHES, main


def test_help_lists_the_benchmarks_and_an_unknown_name_is_one_line(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert ", ".join(BENCHES) in out and "run only when named: cv" in out
    assert main(["latency", "nope"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("unknown benchmark 'nope': one of sim_speed") and "\n" not in err
