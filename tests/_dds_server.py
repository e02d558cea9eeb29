"""`hero sim-server` in a child process for the DDS integration tests: loopback only, a domain of its own."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path


def private_domain() -> int:
    """A loopback domain no other process on this machine uses (hero.deploy.dds.claim_loopback_domain)."""
    from hero.deploy.dds import claim_loopback_domain

    return claim_loopback_domain()


class SimServer:
    def __init__(self, args: list[str], log: Path, domain: int | None = None, timeout: float = 180.0):
        self.domain = domain or private_domain()
        self.log_path = log
        self._log = log.open("w")
        env = dict(os.environ, PYTHONUNBUFFERED="1", MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
        env["PYTHONPATH"] = os.pathsep.join([str(Path(__file__).parents[1] / "src"), env.get("PYTHONPATH", "")])
        self.proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "hero.cli.main",
                "sim-server",
                "--domain",
                str(self.domain),
                "--network-interface",
                "lo",
                *args,
            ],
            stdout=self._log,
            stderr=subprocess.STDOUT,
            env=env,
        )
        end = time.monotonic() + timeout
        while "Ctrl-C stops" not in log.read_text():
            if self.proc.poll() is not None or time.monotonic() > end:
                self.stop()
                raise RuntimeError(f"hero sim-server did not start:\n{log.read_text()}")
            time.sleep(0.1)

    def stop(self) -> str:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()
        return self.log_path.read_text()
