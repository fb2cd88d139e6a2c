"""Process settings made at `import isph`: glibc's malloc keeps freed memory (isph/__init__.py)."""

import os
import platform
import subprocess
import sys

import pytest

glibc_only = pytest.mark.skipif(platform.system() != "Linux" or platform.libc_ver()[0] != "glibc",
                                reason="mallopt is glibc's")

# allocate and free eight touched 3.2 MB arrays (the size of a pair array at ~2e4 particles) a few
# times; print the page faults of each round
_ROUNDS = """
import resource, numpy as np
import isph
def faults_of_round():
    r0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    arrays = [np.ones(400_000) for _ in range(8)]
    del arrays
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - r0
print(isph.MALLOC_TUNED, *[faults_of_round() for _ in range(4)])
"""


def _rounds(env_extra: dict) -> tuple[str, list[int]]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_")}
    env.update(env_extra)
    out = subprocess.run([sys.executable, "-c", _ROUNDS], env=env, capture_output=True, text=True, check=True)
    tuned, *faults = out.stdout.split()
    return tuned, [int(f) for f in faults]


@glibc_only
def test_freed_arrays_are_reused_without_page_faults():
    """After the first round the heap serves the same arrays again: no page is faulted in anew
    (glibc's default, mmap and trimming, faults about 6,000 pages every round)."""
    tuned, faults = _rounds({})
    assert tuned == "True"
    assert max(faults[1:]) < 100, faults


@glibc_only
def test_a_user_malloc_setting_is_left_alone():
    tuned, faults = _rounds({"MALLOC_ARENA_MAX": "2"})
    assert tuned == "False"
    assert min(faults[1:]) > 1000, faults  # glibc's default behaviour, as without isph
