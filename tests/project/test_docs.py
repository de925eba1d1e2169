"""The documentation builds without warnings, executing every notebook on the way.

This is the command the docs' README names; running it here puts it in CI.
"""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_docs_build_without_warnings_and_notebooks_run(tmp_path):
    out = tmp_path / "html"
    proc = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-b", "html", str(ROOT / "docs"), str(out)],
        capture_output=True, text=True, cwd=ROOT, timeout=1800,
    )
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-8000:]
    for page in ("index", "method", "getting_started", "notebooks/01_block_diagram", "notebooks/02_fmu_exchange",
                 "notebooks/03_linearisation_and_tuning", "notebooks/04_paper_reproduction", "notebooks/05_your_robot",
                 "howto/your_robot", "api/identify"):
        assert (out / f"{page}.html").exists(), page
    # the executed notebooks carry their figures into the pages
    assert (out / "notebooks/04_paper_reproduction.html").read_text().count("<img") >= 7
    # The mathematics renders offline: MathJax is the bundled copy, and no page loads a remote script.
    method = (out / "method.html").read_text()
    assert '_static/mathjax/tex-chtml.js' in method and (out / "_static/mathjax/tex-chtml.js").exists()
    import re

    script = re.compile(r'<script[^>]*src="(https?://[^"]+)"')
    remote = {m for page in out.rglob("*.html") for m in script.findall(page.read_text())}
    assert not remote, remote
