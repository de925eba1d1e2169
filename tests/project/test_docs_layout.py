"""The documentation at 1280 px, as headless Chromium lays it out: a one-line top bar, a left
sidebar with the site's pages, and code blocks that show the install command whole.

The pages are built without executing the notebooks (their layout does not depend on the
outputs); a probe page frames each one at 1280 px and measures it in the browser.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(CHROMIUM is None, reason="needs chromium (apt-get install chromium)")]

PROBE = """<html><body><pre id="out">pending</pre>
<iframe id="f" src="{src}" style="width:1280px;height:900px;border:0"></iframe>
<script>
document.getElementById("f").onload = function () {{
  const d = this.contentDocument;
  const tops = Array.from(d.querySelectorAll(".bd-header .navbar-nav > .nav-item, .bd-header .search-button-field"))
    .filter(e => e.offsetParent !== null).map(e => e.getBoundingClientRect().top);
  const cut = Array.from(d.querySelectorAll("article pre"))
    .filter(p => p.scrollWidth > p.clientWidth + 1).map(p => p.textContent.slice(0, 80));
  const side = d.querySelector(".bd-sidebar-primary");
  document.getElementById("out").textContent = JSON.stringify({{
    tops: tops, cut: cut, sidebar_links: side ? side.querySelectorAll("a.reference").length : 0,
    sidebar_text: side ? side.innerText.slice(0, 200) : ""}});
}};
</script></body></html>"""


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("html")
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    subprocess.run([sys.executable, "-m", "sphinx", "-q", "-b", "html", "-D", "nb_execution_mode=off",
                    str(ROOT / "docs"), str(out)], check=True, env=env, capture_output=True, timeout=900)
    return out


def measure(page: Path) -> dict:
    work = Path(tempfile.mkdtemp())
    probe = work / "probe.html"
    probe.write_text(PROBE.format(src=page.as_uri()))
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
           "--disable-component-update", "--no-first-run", "--disable-sync", f"--user-data-dir={work / 'profile'}",
           "--allow-file-access-from-files", "--window-size=1300,950", "--virtual-time-budget=10000", "--dump-dom",
           probe.as_uri()]
    dom = subprocess.run(cmd, capture_output=True, text=True, timeout=120).stdout
    shutil.rmtree(work, ignore_errors=True)
    m = re.search(r'<pre id="out">([^<]*)</pre>', dom)
    assert m and m.group(1) != "pending", dom[-500:]
    return json.loads(m.group(1).replace("&amp;", "&").replace("&quot;", '"'))


@pytest.mark.parametrize("page", ["index.html", "getting_started.html", "method.html", "howto/your_robot.html"])
def test_top_bar_is_one_line_and_the_sidebar_lists_the_site(site, page):
    m = measure(site / page)
    assert len(m["tops"]) >= 3 and max(m["tops"]) - min(m["tops"]) < 20, m["tops"]  # links, More, search
    assert m["sidebar_links"] >= 10, m["sidebar_text"]
    assert "Section Navigation" not in m["sidebar_text"]


@pytest.mark.parametrize("page", ["getting_started.html", "howto/scenarios.html",
                                  "notebooks/03_linearisation_and_tuning.html"])
def test_no_code_block_is_cut(site, page):
    m = measure(site / page)  # the install commands, the scenario how-to's examples, the notebooks' code
    assert m["cut"] == [], m["cut"]
