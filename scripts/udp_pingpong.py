"""What one lockstep hand-over costs without any Python work: a UDP ping-pong between two processes.

Prints the mean round trip, with both processes free to run on any core and then both on one core
(the way ``rasmc-offboard sitl`` runs a lockstep flight, ``lab/sitl.py: one_core``). Linux only.

    python scripts/udp_pingpong.py [exchanges]
"""

from __future__ import annotations

import os
import select
import socket
import sys
import time


def round_trip_us(exchanges: int) -> float:
    here = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    there = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    here.bind(("127.0.0.1", 0))
    there.bind(("127.0.0.1", 0))
    if os.fork() == 0:  # the answering side, like the node: a short answer to each datagram
        for _ in range(exchanges):
            data, _ = there.recvfrom(2048)
            there.sendto(data[:60], here.getsockname())
        os._exit(0)
    tick = b"x" * 120  # about a tick's two frames
    started = time.perf_counter()
    for _ in range(exchanges):
        here.sendto(tick, there.getsockname())
        select.select([here], [], [])
        here.recvfrom(2048)
    elapsed = time.perf_counter() - started
    os.wait()
    return elapsed / exchanges * 1e6


def main() -> None:
    exchanges = int(sys.argv[1]) if len(sys.argv) > 1 else 5600
    print(f"any core: {round_trip_us(exchanges):.1f} us per round trip ({exchanges} exchanges)")
    core = min(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {core})
    print(f"one core ({core}): {round_trip_us(exchanges):.1f} us per round trip")


if __name__ == "__main__":
    main()
