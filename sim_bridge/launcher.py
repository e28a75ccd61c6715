"""Start a bridge as a subprocess, wait until it is ready, and always stop it.

For tests and the benchmark: ``with BridgeProcess(["--instance", "7", "--lockstep"]) as b:``
gives a running bridge; leaving the block sends SIGTERM (then SIGKILL if it hangs) and
keeps the exit summary line in ``b.summary``.
"""

from __future__ import annotations

import os
import selectors
import signal
import subprocess
import sys
import time
from types import TracebackType

READY_PREFIX = "rasmc-sim-bridge ready:"


class BridgeProcess:
    def __init__(self, args: list[str], *, ready_timeout_s: float = 60.0) -> None:
        self.args = args
        self.ready_timeout_s = ready_timeout_s
        self.proc: subprocess.Popen[str] | None = None
        self.output: list[str] = []
        self.summary = ""
        self.startup_s = 0.0

    def start(self) -> BridgeProcess:
        started = time.perf_counter()
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.proc = subprocess.Popen([sys.executable, "-m", "sim_bridge", *self.args], stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True, env=env)
        sel = selectors.DefaultSelector()
        sel.register(self.proc.stdout, selectors.EVENT_READ)  # type: ignore[arg-type]
        deadline = started + self.ready_timeout_s
        try:
            # Line by line, each read only after select: a readline() could buffer the next line too, and
            # select would not wake for it.
            while not any(line.startswith(READY_PREFIX) for line in self.output):
                if not sel.select(timeout=max(0.0, deadline - time.perf_counter())):
                    raise TimeoutError(f"bridge not ready after {self.ready_timeout_s} s: {self.output}")
                line = self._read_line()
                if not line:
                    raise RuntimeError(f"bridge exited ({self.proc.wait()}): {''.join(self.output)}")
                self.output.append(line)
        except BaseException:
            self.stop()
            raise
        finally:
            sel.close()
        self.startup_s = time.perf_counter() - started
        return self

    def _read_line(self) -> str:
        """One line straight from the pipe (bytes up to a newline; '' at end of file), no buffering ahead."""
        fd = self.proc.stdout.fileno()  # type: ignore[union-attr]
        data = bytearray()
        while not data.endswith(b"\n"):
            byte = os.read(fd, 1)
            if not byte:
                break
            data += byte
        return data.decode(errors="replace")

    def stop(self) -> int | None:
        proc = self.proc
        if proc is None:
            return None
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                out, _ = proc.communicate(timeout=10.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                out, _ = proc.communicate()
        else:
            out, _ = proc.communicate()
        self.output.extend(out.splitlines(keepends=True))
        lines = [ln for ln in self.output if ln.startswith("rasmc-sim-bridge: sim")]
        self.summary = lines[-1].strip() if lines else ""
        self.proc = None
        return proc.returncode

    def __enter__(self) -> BridgeProcess:
        return self.start()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.stop()
