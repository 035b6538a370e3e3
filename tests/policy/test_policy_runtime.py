"""The malloc tuning of CPU training: a tuned process keeps what it frees until it is released."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from umigen.policy.constants import MALLOC_ENV

ROOT = Path(__file__).resolve().parents[2]
CHILD = """
import json, numpy as np
from umigen.policy.runtime import malloc_tuned, release_freed_memory
def rss_gb():
    return int(open("/proc/self/statm").read().split()[1]) * 4096 / 1e9
blocks = [np.ones(10**6) for _ in range(64)]  # 0.5 GB in 8 MB blocks
peak = rss_gb()
del blocks
freed = rss_gb()
release_freed_memory()
print(json.dumps({"tuned": malloc_tuned(), "peak": peak, "freed": freed, "released": rss_gb()}))
"""


def test_a_tuned_process_keeps_freed_memory_until_released() -> None:
    env = {**os.environ, **MALLOC_ENV, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True, check=True)
    r = json.loads(out.stdout.splitlines()[-1])
    assert r["tuned"] and r["peak"] > 0.5
    assert r["freed"] > 0.5  # glibc, tuned, gives nothing back by itself
    assert r["released"] < r["peak"] - 0.4
