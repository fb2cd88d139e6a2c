"""Fast entry points (issue 13, point 6): `isph --help` and `--version` import nothing numerical,
and importing isph's figure modules leaves the user's matplotlib backend alone."""

import subprocess
import sys


def _imported_modules(*args):
    proc = subprocess.run([sys.executable, "-X", "importtime", "-m", "isph.cli", *args], capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]
    names = {line.split("|")[-1].strip() for line in proc.stderr.splitlines() if line.startswith("import time:")}
    return proc.stdout, names


def test_help_and_version_import_neither_numba_nor_scipy_nor_matplotlib():
    for args in (["--help"], ["--version"]):
        out, names = _imported_modules(*args)
        assert "isph" in out
        heavy = {n for n in names if n.split(".")[0] in ("numba", "scipy", "matplotlib", "numpy", "pyamg")}
        assert not heavy, sorted(heavy)[:5]


def test_help_still_lists_every_command_and_a_command_help_is_complete():
    out, _ = _imported_modules("--help")
    for command in ("accuracy", "bench", "cases", "check", "run", "plot", "validate", "studies", "study", "schema"):
        assert command in out
    out, _ = _imported_modules("run", "--help")
    assert "--overwrite" in out and "{sph,sfdi,mls,c1ki}" in out


def test_importing_the_figure_modules_keeps_the_users_backend():
    code = ("import matplotlib; matplotlib.use('svg'); import isph.study.plots, isph.study.wave_reports; "
            "print(matplotlib.get_backend())")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "svg"
