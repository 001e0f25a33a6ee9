"""The compiled libraries load with SIGINT blocked, also when a command imports them late."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

_LATE = """
import os, sys
from smismo.cli import main
main(["trim", "--velocity", "0.03", "--load", "100kN", "--rod-pressure", "20bar"])
late = [name for name in ("scipy.optimize", "control", "osqp") if name in sys.modules]
import threading, time, importlib.machinery, importlib.resources, copy


def late_imports():  # loaded now, after the command, in a thread of the program's
    import control, osqp, scipy.optimize


loading = threading.Thread(target=late_imports)
loading.start()
loading.join()
for _ in range(500):  # the thread's own task goes a moment after join
    if not os.path.exists(f"/proc/self/task/{loading.native_id}"):
        break
    time.sleep(0.01)
fblas = sys.modules["scipy.linalg._fblas"].__loader__
assert isinstance(fblas, importlib.machinery.ExtensionFileLoader) and fblas._smismo_masked
copy.copy(fblas)
assert importlib.resources.files("scipy").joinpath("__init__.py").is_file()  # its reader
ts = os.listdir("/proc/self/task")
masks = [int(next(l for l in open(f"/proc/self/task/{t}/status") if l.startswith("SigBlk"))
              .split()[1], 16) for t in sorted(ts, key=int)]
print(" ".join(late) or "-", len(ts), *[(m >> 1) & 1 for m in masks])
"""


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="no /proc here")
def test_libraries_imported_after_a_command_start_threads_that_block_ctrl_c() -> None:
    """``smismo trim`` needs neither scipy.optimize nor python-control; loaded later, from
    another thread, the threads their BLAS starts still leave SIGINT to the main thread."""
    limits = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
    env = {name: value for name, value in os.environ.items() if name not in limits}
    done = subprocess.run(
        [sys.executable, "-c", _LATE], capture_output=True, text=True, env=env, timeout=300
    )
    assert done.returncode == 0, done.stderr[-2000:]
    late, count, main, *others = done.stdout.splitlines()[-1].split()
    assert late == "-"  # the command loaded none of them
    assert int(count) > 1 and main == "0" and others and all(m == "1" for m in others)
