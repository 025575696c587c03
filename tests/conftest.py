import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from snowmps.scenario.paths import package_data



def pytest_configure(config):
    """Under pytest-xdist (``addopts``: a worker per core) each worker runs numba on one thread:
    two workers with two threads each on two cores ran the suite several times slower than one
    process. The thread pool keeps its size, so a test may still ask for two
    (test_multigrid's comparison of thread counts); results do not depend on the count."""
    if os.environ.get("PYTEST_XDIST_WORKER"):
        import numba

        numba.set_num_threads(1)


# the terrain inputs of the tests: the package's own (the shipped scenarios' AvaFrame track)
# and the test-only cropped ISeeSnow tracks (tests/data/README.md)
TERRAIN_ROOTS = (package_data() / "terrain", Path(__file__).parent / "data" / "terrain")


def terrain_file(name: str) -> Path:
    """A terrain input by its path under a terrain folder, e.g.
    ``avaframe-testCom1DFA/DEM_PF_Topo.asc``; a file in neither folder fails the test."""
    for root in TERRAIN_ROOTS:
        if (root / name).is_file():
            return root / name
    pytest.fail(f"test input {name} is in none of {', '.join(map(str, TERRAIN_ROOTS))}")


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def _browser():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if shutil.which(name):
            return shutil.which(name)
    return None


HARNESS = """<!DOCTYPE html><html><head><title>pending</title></head><body>
<iframe id="f" src="{page}" width="1200" height="900"></iframe><script>
document.getElementById("f").onload = function () {{
  var d = this.contentDocument, imgs = Array.prototype.slice.call(d.images);
  var ok = imgs.filter(function (i) {{ return i.complete && i.naturalWidth > 0; }});
  document.title = "IMAGES " + ok.length + "/" + imgs.length + " SECTIONS " +
                   d.querySelectorAll("h2").length;
}};</script></body></html>"""


@pytest.fixture
def render():
    """Load an HTML page in headless Chromium: (images rendered, images, h2 sections).
    Skips where no Chromium is installed (unless SNOWMPS_REQUIRE_BROWSER is set)."""
    browser = _browser()
    if browser is None:
        if os.environ.get("SNOWMPS_REQUIRE_BROWSER"):
            pytest.fail("SNOWMPS_REQUIRE_BROWSER is set but no Chromium is installed")
        pytest.skip("no Chromium on this machine (apt-get install chromium)")

    def run(page):
        harness = page.parent / f"harness-{page.stem}.html"
        harness.write_text(HARNESS.format(page=page.name))
        dom = subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu",
                              "--allow-file-access-from-files", "--virtual-time-budget=15000",
                              "--dump-dom", harness.as_uri()], capture_output=True, text=True,
                             timeout=120).stdout
        harness.unlink()
        found = re.search(r"<title>IMAGES (\d+)/(\d+) SECTIONS (\d+)</title>", dom)
        assert found, dom[:500]
        return tuple(int(g) for g in found.groups())

    return run
