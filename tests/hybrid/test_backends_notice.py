"""The compiled backend says when it compiles a new loop shape: once, with the estimate and the cache folder."""

from __future__ import annotations

import sys

import balsi
from balsi.hybrid import backends
from balsi.hybrid.backends import Readiness, compile_notices

from support.kernel_blocks import bouncing_ball


def test_a_new_shape_is_announced_once_where_the_caller_says_and_auto_compiles_nothing(tmp_path, monkeypatch,
                                                                                      capsys):
    monkeypatch.setenv("BALSI_CACHE_DIR", str(tmp_path))
    for name in [n for n in sys.modules if n.startswith("balsi_kernel_diagram")]:  # held from another cache
        monkeypatch.delitem(sys.modules, name)
    said: list[str] = []
    with compile_notices(said.append):
        auto = balsi.simulate(bouncing_ball(), [1.0, 0.0], 1.0, backend="auto")
        assert auto.stats["backend"] == "python" and said == []   # auto on a new shape: no compile, no notice
        first = balsi.simulate(bouncing_ball(), [1.0, 0.0], 1.0, backend="compiled")
        again = balsi.simulate(bouncing_ball(), [1.0, 0.0], 1.0, backend="compiled")
    assert first.stats["backend"] == again.stats["backend"] == "compiled"
    assert len(said) == 1, said   # the second run loads the cached module: nothing to say
    assert said[0].startswith("compiling the loop for this shape once (~")
    assert said[0].endswith(f"s, cached in {tmp_path / 'kernels'})")
    assert capsys.readouterr().err == ""   # it went to the caller, not to stderr


def test_without_a_receiver_the_notice_goes_to_stderr(capsys):
    ready = Readiness(True, False, "", "balsi_kernel_diagram_x", 41.6, "default", "/somewhere/kernels")
    backends._announce(ready)
    said = "balsi: compiling the loop for this shape once (~42 s, cached in /somewhere/kernels)\n"
    assert capsys.readouterr().err == said
    with compile_notices(lambda text: None):   # silenced (--quiet)
        backends._announce(ready)
    assert capsys.readouterr().err == ""
