"""Row gathers for the per-scan hot paths: `rows(a, index)` = a[index], `rows_where(a, mask)` = a[mask].

numpy's fancy indexing of an N×3 or N×3×3 array costs far more than np.take / np.compress along axis 0
for the same rows (numpy 2.4, 4000 rows of 3: 41 against 8 µs; a boolean mask: 56 against 11 µs; 20 000
rows by mask: 313 against 48 µs), and a scan makes a few hundred such gathers. Same values in the same
order, so results are bit-identical. 1-D arrays index as fast either way.
"""

from __future__ import annotations

import numpy as np


def rows(a: np.ndarray, index: np.ndarray) -> np.ndarray:
    return np.take(a, index, axis=0)


def rows_where(a: np.ndarray, mask: np.ndarray) -> np.ndarray:
    return np.compress(mask, a, axis=0)
