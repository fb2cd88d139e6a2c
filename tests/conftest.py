"""Shared test inputs, and the `isph` command line run in this process."""

import os
import warnings
from dataclasses import dataclass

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


def pytest_configure(config):
    """Tests run in several processes (pytest -n, as `make test` does) share the cores: each process
    computes on cores / processes Numba threads instead of all of them. Results do not depend on the
    thread count (docs/performance.md); the tests about threads set their own."""
    workers = os.environ.get("PYTEST_XDIST_WORKER_COUNT")
    if workers:
        import numba

        share = (os.cpu_count() or 1) // max(1, int(workers))
        numba.set_num_threads(max(1, min(share, numba.config.NUMBA_NUM_THREADS)))


@dataclass
class CliResult:
    """What `isph ARGS` gave: its exit code and what it printed (the fields of subprocess.CompletedProcess)."""

    returncode: int
    stdout: str
    stderr: str


def _isph_main(*args) -> int:
    """``isph ARGS`` in this process (isph.cli.main): its exit code."""
    from isph.cli import main

    shown = warnings.showwarning  # `isph run` prints warnings its own way: put the test's back after
    try:
        return main([str(a) for a in args])
    except SystemExit as exc:  # argparse: --help, --version and usage errors
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    finally:
        warnings.showwarning = shown


@pytest.fixture(scope="session")
def isph_main():
    """``isph_main(*args)`` runs ``isph ARGS`` in this process and returns its exit code (for fixtures
    shared by several tests; what it prints goes to the test's captured output)."""
    return _isph_main


@pytest.fixture
def isph_cli(capsys):
    """``isph_cli(*args)`` runs ``isph ARGS`` in this process through isph.cli.main and returns its exit
    code, stdout and stderr, as subprocess.run would. It spares a test the second or two of starting
    Python and loading Numba's compiled code that a subprocess costs; the tests about the process itself
    (signals, kills and resume, import-time behaviour, the entry point) start a real one."""

    def run(*args) -> CliResult:
        capsys.readouterr()  # only this command's output
        code = _isph_main(*args)
        out = capsys.readouterr()
        return CliResult(code, out.out, out.err)

    return run
