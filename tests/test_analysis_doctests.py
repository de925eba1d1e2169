"""The Examples sections of the analysis modules run as written."""

import doctest
import importlib
import importlib.util

import pytest

MODULES = [
    "balsi.analysis.linearise", "balsi.analysis.stability", "balsi.analysis.metrics", "balsi.analysis.noise",
    "balsi.analysis.study", "balsi.analysis.design", "balsi.analysis.executors", "balsi.analysis.table",
    "balsi.analysis.sweep", "balsi.analysis.tuning", "balsi.analysis.baselines", "balsi.analysis.progress",
    "balsi.analysis.jsonio", "balsi.control.slotine_li", "balsi.plotting.analysis", "balsi.cli.tune",
    "balsi.cli.compare", "balsi.cli.sweep",
]
# Examples that need the optional 'distributed' package.
NEEDS_DISTRIBUTED = {"balsi.analysis.executors.DaskExecutor"}


@pytest.mark.parametrize("name", MODULES)
def test_examples(name):
    module = importlib.import_module(name)
    have_distributed = importlib.util.find_spec("distributed") is not None
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    tests = [t for t in doctest.DocTestFinder().find(module, name)
             if t.examples and (have_distributed or t.name not in NEEDS_DISTRIBUTED)]
    for t in tests:
        runner.run(t)
    result = runner.summarize(verbose=False)
    assert result.attempted > 0 and result.failed == 0
