"""Open a page in headless Chromium with the network off, as the pages' tests need.

Without Chromium the tests skip, except under CI=true (``.ci/run`` installs it), where they fail.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

IN_CI = os.environ.get("CI", "").lower() == "true"
#: Every request the page might try goes nowhere: no DNS, a dead proxy, no background traffic.
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
         "--disable-background-networking", "--disable-component-update", "--no-first-run", "--disable-sync",
         "--host-resolver-rules=MAP * ~NOTFOUND", "--proxy-server=127.0.0.1:9", "--proxy-bypass-list=<-loopback>",
         "--enable-logging=stderr", "--v=0"]


def chromium() -> str:
    """The Chromium executable; skips the test where there is none (fails in CI)."""
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        if IN_CI:
            pytest.fail("chromium is required in CI (.ci/run installs it: apt-get install chromium)")
        pytest.skip("chromium not installed (Debian package chromium); required in CI")
    return exe


def _run(page: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    return _run_url(page.resolve().as_uri(), *extra)


def isolated_copy(page: Path, folder: Path) -> Path:
    """The page alone in a fresh folder: whatever it shows must come from the file itself."""
    folder.mkdir(parents=True, exist_ok=True)
    return Path(shutil.copy(page, folder / page.name))


def _run_url(url: str, *extra: str) -> subprocess.CompletedProcess[str]:
    with tempfile.TemporaryDirectory() as profile:
        return subprocess.run([chromium(), *FLAGS, f"--user-data-dir={profile}", *extra, url],
                              capture_output=True, text=True, timeout=180, check=False)


def dom(page: Path, fragment: str = "") -> tuple[str, str]:
    """The page's DOM after load (scripts run) and Chromium's log; ``fragment`` is put after ``#``."""
    proc = _run_url(page.resolve().as_uri() + (f"#{fragment}" if fragment else ""), "--virtual-time-budget=5000",
                    "--dump-dom")
    return proc.stdout, proc.stderr


def page_requests(netlog: Path) -> list[str]:
    """URLs of the network requests the page made, from Chromium's NetLog.

    The browser's own background requests have no initiator ("not an origin"); a page opened
    from a file has the opaque origin "null".
    """
    log = json.loads(netlog.read_text(encoding="utf-8"))
    start = log["constants"]["logEventTypes"]["URL_REQUEST_START_JOB"]
    return [e["params"]["url"] for e in log["events"] if e["type"] == start and "url" in e.get("params", {})
            and e["params"].get("initiator") != "not an origin"]


def open_page(page: Path) -> tuple[dict[str, str], str, list[str]]:
    """The ``data-*`` attributes of ``<html>`` after load (scripts run), Chromium's log, and the
    network requests the page made."""
    with tempfile.TemporaryDirectory() as tmp:
        netlog = Path(tmp) / "netlog.json"
        proc = _run_url(page.resolve().as_uri(), "--virtual-time-budget=5000", "--dump-dom",
                        f"--log-net-log={netlog}")
        requests = page_requests(netlog)
    head = proc.stdout.split(">", 2)[:2]
    attrs = dict(re.findall(r'data-([a-z-]+)="([^"]*)"', "".join(head)))
    return attrs, proc.stderr, requests


def screenshot(page: Path, png: Path, size: tuple[int, int] = (1280, 800)) -> np.ndarray:
    """A screenshot of the page as an (h, w, 3) float array in [0, 1]."""
    import matplotlib.image as mpimg

    _run(page, f"--screenshot={png}", f"--window-size={size[0]},{size[1]}", "--virtual-time-budget=5000")
    assert png.is_file(), "chromium wrote no screenshot"
    return np.asarray(mpimg.imread(png))[..., :3]


def requests_in_log(log: str) -> list[str]:
    """Lines of Chromium's log about a network request or a blocked load."""
    return [ln for ln in log.splitlines() if re.search(r"net::ERR|Refused to (load|connect)|Failed to load", ln)]


def external_references(html: str) -> list[str]:
    """``src``/``href``/``url()`` values that would make a request: anything but data: URLs and anchors."""
    refs = re.findall(r"""(?:src|href)\s*=\s*["']([^"']*)["']|url\(\s*["']?([^"')]*)""", html)
    values = [a or b for a, b in refs]
    return [v for v in values if v and not v.startswith(("data:", "#")) and v != "animation.html"]
