"""A campaign's pool workers die with their driver: killing the driver (SIGKILL, no chance to
clean up) leaves no orphaned worker computing on."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest


def _children(pid: int) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if int(fields[1]) == pid and fields[0] != "Z":
            found.append(int(entry.name))
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="parent-death signal is Linux's")
def test_workers_die_with_a_killed_driver(tmp_path):
    spec = tmp_path / "slow.toml"
    spec.write_text('name = "slow"\nseed = 1\nreplicates = 4\n[scenarios]\nnames = ["paper-5.2"]\n'
                    '[[controllers]]\nname = "nmpc-oc"\n')
    driver = subprocess.Popen([sys.executable, "-m", "workbench", "campaign", str(spec), "--workers", "2",
                               "--out", str(tmp_path / "out"), "--no-progress"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        workers: list[int] = []
        while time.monotonic() < deadline and len(workers) < 2:
            time.sleep(0.5)
            workers = _children(driver.pid)
        assert len(workers) >= 2, "the pool's workers did not start"
        time.sleep(2.0)  # inside their jobs
        os.kill(driver.pid, signal.SIGKILL)
        driver.wait(timeout=10)
        deadline = time.monotonic() + 15
        while time.monotonic() < deadline and any(_alive(w) for w in workers):
            time.sleep(0.2)
        assert not any(_alive(w) for w in workers)
    finally:
        if driver.poll() is None:
            driver.kill()
