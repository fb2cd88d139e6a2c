"""Shared test inputs."""

import pytest

#: a column on a bed with a wall on its left only: water runs off the bed's right end and is removed
SPILL = """
name = "spill"
[resolution]
dx = 0.05
[time]
t_end = 0.8
dt = 1e-3
cfl = 0.2
[[walls]]
name = "bed"
points = [[0.0, 1.0], [0.0, 0.0], [1.0, 0.0]]
[[fluid]]
name = "column"
min = [0.0, 0.0]
max = [0.5, 0.5]
"""


@pytest.fixture
def spill_case_file(tmp_path):
    """The SPILL case as a file in tmp_path."""
    path = tmp_path / "spill.toml"
    path.write_text(SPILL)
    return path
