"""The co-simulation driver's event buffers: aligned on a huge page, independent, full size."""

from __future__ import annotations

import numpy as np
import pytest

from balsi.fmi.cosim_driver import HUGE_PAGE, fresh_rows


@pytest.mark.parametrize(("rows", "cols"), [(4096, 61), (4096, 33), (9000, 61), (4096, 3), (10, 1)])
def test_fresh_rows_start_on_a_huge_page_and_hold_their_rows(rows: int, cols: int) -> None:
    a, b = fresh_rows(rows, cols), fresh_rows(rows, cols)
    assert a.shape == (rows, cols) and a.dtype == np.float64 and a.flags.c_contiguous and a.flags.writeable
    big = rows * cols * 8 >= HUGE_PAGE // 2  # a smaller one is an ordinary array (a huge page would be mostly empty)
    assert (a.ctypes.data % HUGE_PAGE == 0 and b.ctypes.data % HUGE_PAGE == 0) or not big
    a[:] = np.arange(rows * cols, dtype=float).reshape(rows, cols)
    b[:] = -1.0
    # the whole block belongs to a alone: b's writes leave it as written
    assert np.array_equal(a.ravel(), np.arange(rows * cols, dtype=float))
    assert not big or (a.base is not None and a.base.nbytes >= rows * cols * 8 + HUGE_PAGE)
