"""The routing statements of the fused module: loops over runs, the same values as the matrices."""

from __future__ import annotations

import numpy as np
import pytest

from balsi.hybrid.compiled.fuse import _copies, _routed


def _run(lines: list[str], **arrays: np.ndarray) -> None:
    """Execute generated body lines (as the fused module's functions would, in Python)."""
    exec("\n".join(lines).replace("\n        ", "\n    "), {}, arrays)  # noqa: S102 - the code under test


@pytest.mark.parametrize("seed", range(5))
def test_copies_write_every_pair_and_nothing_else(seed):
    rng = np.random.default_rng(seed)
    src = rng.normal(size=40)
    # a run of consecutive pairs (as routing produces them) among single picks, distinct targets
    targets = rng.permutation(np.arange(20, 60))[:20].tolist()
    pairs = [(i, 5 + i) for i in range(8)] + list(zip(targets, rng.integers(0, 40, size=20).tolist()))
    dst = np.full(60, np.nan)
    _run(_copies(pairs, "dst", "src"), dst=dst, src=src)
    expected = np.full(60, np.nan)
    for d, s in pairs:  # brute force, one pair at a time
        expected[d] = src[s]
    np.testing.assert_array_equal(dst, expected)


def test_copies_make_one_loop_per_run():
    lines = _copies([(10, 0), (11, 1), (12, 2), (20, 7), (30, 3), (31, 4)], "ud", "V")
    assert lines == ["for i in range(3):\n        ud[10 + i] = V[0 + i]", "ud[20] = V[7]",
                     "for i in range(2):\n        ud[30 + i] = V[3 + i]"]
    assert _copies([], "ud", "V") == []


@pytest.mark.parametrize("seed", range(5))
def test_routed_rows_equal_the_matrix_times_v(seed):
    rng = np.random.default_rng(seed)
    n_rows, n_v = 12, 9
    W = np.zeros((n_rows, n_v))
    for r in range(n_rows):  # picks (weight 1), weighted sums, and empty rows
        kind = r % 3
        if kind == 0:
            W[r, rng.integers(n_v)] = 1.0
        elif kind == 1:
            W[r, rng.choice(n_v, size=2, replace=False)] = rng.normal(size=2)
    V = rng.normal(size=n_v)
    out = np.full(n_rows + 4, np.nan)
    _run(_routed(W, 4, "out"), out=out, V=V)
    np.testing.assert_allclose(out[4:], W @ V, rtol=1e-15, atol=0)
    assert np.isnan(out[:4]).all()
