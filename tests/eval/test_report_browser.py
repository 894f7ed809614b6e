"""report.html in a real headless browser (Chromium, Debian's `chromium` package; `.ci/run`
installs it): the page fits its window without horizontal scrolling, every figure loads, and the
screenshot has content. Under CI a missing browser is a failure, elsewhere a skip with the
reason."""

import os
import shutil
import subprocess

import pytest

from aeroio.cli import main

WIDTH = 1280


@pytest.fixture(scope="module")
def chromium():
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        if os.environ.get("CI"):
            pytest.fail("CI is set but chromium is missing (apt-get install chromium)")
        pytest.skip("chromium not installed (apt-get install chromium)")
    return exe


def _browser(exe, *args):
    return subprocess.run([exe, "--headless", "--no-sandbox", "--disable-gpu",
                           "--hide-scrollbars", f"--window-size={WIDTH},2400", *args],
                          capture_output=True, text=True, timeout=120)


def test_report_fits_the_window_and_every_figure_loads(tmp_path, sim_files, checkpoints,
                                                        chromium):
    import matplotlib.image as mpimg

    out = tmp_path / "ev"
    args = ["evaluate", str(sim_files / "f0.h5"), "-o", str(out)]
    for name, ck in checkpoints.items():
        args += ["-m", f"{name}={ck}"]
    assert main(args) == 0
    page = out / "probe.html"  # the report plus a probe that reports what the browser laid out
    page.write_text((out / "report.html").read_text() + (
        "<script>window.onload = () => { document.body.setAttribute('data-probe', "
        "[document.documentElement.scrollWidth, document.images.length, "
        "[...document.images].filter(i => i.complete && i.naturalWidth > 0).length].join(',')); "
        "};</script>"))
    dom = _browser(chromium, "--virtual-time-budget=5000", "--dump-dom", page.as_uri()).stdout
    probe = dom.split('data-probe="', 1)[1].split('"', 1)[0]
    scroll, n_img, n_loaded = map(int, probe.split(","))
    assert scroll <= WIDTH, f"page is {scroll} px wide in a {WIDTH} px window"
    assert n_img >= 10 and n_loaded == n_img
    shot = tmp_path / "report.png"
    _browser(chromium, f"--screenshot={shot}", (out / "report.html").as_uri())
    img = mpimg.imread(shot)
    assert img.shape[1] == WIDTH and img[..., :3].std() > 0.05
