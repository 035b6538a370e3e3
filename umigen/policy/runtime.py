"""Process-level setting for CPU policy training and benchmarks: glibc malloc tuning.

DP3's point encoder allocates large activations every step; with glibc's defaults they are mmap'ed and
unmapped each time. ``MALLOC_MMAP_MAX_=0 MALLOC_TRIM_THRESHOLD_=100000000000`` keeps them in the heap
(faster CPU training steps: ``docs/performance.md``; ``bench/policy.py --no-malloc-tuning`` against
the default measures it).
glibc reads them once, at process start, so a command that trains calls
``reexec_with_malloc_tuning()`` first thing: it re-executes the same command line with the variables
set (``umigen train`` and ``bench/policy.py`` do). Setting them in the shell works too:
``MALLOC_MMAP_MAX_=0 MALLOC_TRIM_THRESHOLD_=100000000000 python -m ...``.

The price: a tuned process never gives freed memory back by itself, so one that trains after other
large work (a collection's episodes, in ``umigen experiment tables``) would keep that work's peak for
good. ``release_freed_memory`` hands it back (glibc's ``malloc_trim``); ``train`` calls it before and
after training.
"""

from __future__ import annotations

import ctypes
import os
import sys

from umigen.policy.constants import MALLOC_ENV


def malloc_tuned() -> bool:
    """Whether this process started with ``MALLOC_ENV`` in its environment."""
    return all(os.environ.get(k) == v for k, v in MALLOC_ENV.items())


def reexec_with_malloc_tuning() -> None:
    """Replace this process by the same command with ``MALLOC_ENV`` set; returns only if already set."""
    if malloc_tuned():
        return
    sys.stdout.flush()
    sys.stderr.flush()
    os.execve(sys.executable, [sys.executable, *sys.orig_argv[1:]], {**os.environ, **MALLOC_ENV})


def release_freed_memory() -> None:
    """Return the memory this process has freed to the system (``malloc_trim``; a no-op untuned)."""
    if malloc_tuned():
        ctypes.CDLL("libc.so.6").malloc_trim(0)
