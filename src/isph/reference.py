"""Measured reference data shipped with the package (src/isph/data, sources in each file's header).

* Martin & Moyce (1952) Table 2: surge front Z = z/L against T = t sqrt(2 g / L).
* Martin & Moyce (1952) Table 6: residual column height over the initial height against
  tau = t sqrt(g / L).

L is the initial column width; the experiment's column was 2L high, like the built-in dam break.
"""

from __future__ import annotations

from importlib import resources

import numpy as np


def read_table(name: str) -> tuple[list[str], np.ndarray]:
    """(column names, data) of a shipped CSV file whose header lines start with '#'."""
    text = resources.files("isph").joinpath("data", name).read_text()
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]
    header = lines[0].split(",")
    data = np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]])
    return header, data


def martin_moyce_front() -> tuple[np.ndarray, np.ndarray]:
    """(T, Z): Martin & Moyce Table 2."""
    _, d = read_table("martin_moyce_1952_table_surge_front.csv")
    return d[:, 0], d[:, 1]


def martin_moyce_column() -> tuple[np.ndarray, np.ndarray]:
    """(tau, H / H0): Martin & Moyce Table 6."""
    _, d = read_table("martin_moyce_1952_table_residual_height.csv")
    return d[:, 0], d[:, 1]
