"""The operating-system side of the node's real time: scheduling, memory, CPU placement, idle.

Each step is taken only where the process may (``--realtime auto``) and reported in the node's
status (``loop.scheduling``); none is needed for the node to run, only for it to run on time.

- SCHED_FIFO 10 for the loop thread, and ``mlockall`` so that no page fault lands in a tick.
- :class:`TxColocation`: the loop thread and zenoh's transmit threads on one CPU.
- :class:`IdlePoll`: that CPU polls instead of halting when idle.

The last two were measured with ``python -m service.bench_live`` on the 2-vCPU VM this project is
built on (``README.md``, "The node"); the figures are in the class docstrings.
"""

from __future__ import annotations

import fcntl
import os
import sys
import tempfile
import threading


def try_realtime(mode: str) -> str:
    """SCHED_FIFO for the calling (loop) thread and its memory locked, where the process may."""
    if mode == "off":
        return "normal (realtime off)"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
        rt = "SCHED_FIFO 10"
    except (PermissionError, OSError, AttributeError) as e:
        return f"normal (SCHED_FIFO not permitted: {e.__class__.__name__})"
    try:  # no page fault in the loop: mlockall(MCL_CURRENT | MCL_FUTURE)
        import ctypes

        if ctypes.CDLL("libc.so.6", use_errno=True).mlockall(3) == 0:
            rt += ", memory locked"
    except OSError:
        pass
    return rt


class TxColocation:
    """The loop thread and zenoh's transmit threads on one CPU; every other thread on all of them.

    The node's outputs are five ``put`` calls in a row. zenoh's TX task, woken by the first, would
    otherwise run on the other CPU while the loop is still writing the batch; finding the batch
    locked or still growing, it backs off on a tokio timer, whose 1 ms resolution holds the whole
    tick's batch back by one or two periods (measured: 5-10 % of the ticks arrived a period late,
    tick-to-arrival p99 2.2 ms; with the TX thread on the loop's CPU, 0.6-0.7 ms). There the TX
    thread runs only once the loop has put all five and gone to sleep, finds the batch complete and
    sends it at once. zenoh starts its TX threads with the first link, so :meth:`check` (one
    ``stat``) is called again in the loop's spare time and re-applies when the thread count
    changes."""

    def __init__(self, cpu: int | None = None, lock_dir: str | None = None):
        allowed = sorted(os.sched_getaffinity(0))
        self.all = set(allowed)
        if cpu is not None and cpu not in self.all:
            raise ValueError(f"CPU {cpu} is not one this process may use ({allowed})")
        self.lock_fd: int | None = None
        self.shared = False
        self.cpu = cpu if cpu is not None else self._claim(allowed, lock_dir or tempfile.gettempdir())
        self.loop_tid: int | None = None
        self.nthreads = -1
        self.tx = 0  # TX threads placed on the loop's CPU

    def _claim(self, allowed: list[int], lock_dir: str) -> int:
        """The highest CPU no other node on this machine has claimed (an flock on
        ``vdm-cpuN.lock``, released by the kernel when the process ends), so that two nodes do not
        share one CPU while another is free; the last one, shared, if every one is taken."""
        for c in reversed(allowed):
            try:
                fd = os.open(os.path.join(lock_dir, f"vdm-cpu{c}.lock"), os.O_RDWR | os.O_CREAT, 0o666)
            except OSError:
                continue
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                os.close(fd)
                continue
            self.lock_fd = fd
            return c
        self.shared = True
        return allowed[-1]

    def release(self) -> None:
        if self.lock_fd is not None:
            os.close(self.lock_fd)
            self.lock_fd = None

    def pin_loop(self) -> None:
        """Pin the calling thread (the loop) to the chosen CPU."""
        self.loop_tid = threading.get_native_id()
        os.sched_setaffinity(0, {self.cpu})

    def check(self) -> None:
        try:
            n = os.stat("/proc/self/task").st_nlink
        except OSError:
            return
        if n != self.nthreads:
            self.nthreads = n
            self.apply()

    def apply(self) -> None:
        tx = 0
        for entry in os.listdir("/proc/self/task"):
            tid = int(entry)
            if tid == self.loop_tid:
                continue
            try:
                with open(f"/proc/self/task/{entry}/comm") as f:
                    is_tx = f.read().startswith("tx-")
                # threads inherit their creator's mask: put back the full set on every other one
                os.sched_setaffinity(tid, {self.cpu} if is_tx else self.all)
                tx += is_tx
            except OSError:  # the thread ended meanwhile
                continue
        self.tx = tx


class IdlePoll:
    """The loop's CPU polls when idle instead of halting; the other CPUs are left alone.

    A halted virtual CPU is descheduled by the hypervisor, and the loop's next timer interrupt
    waits for the host to run it again: 0.2-0.5 ms late, often more than a period. The per-CPU PM
    QoS resume-latency request (``/sys/devices/system/cpu/cpuN/power/pm_qos_resume_latency_us``
    set to ``n/a``: no latency accepted) makes the cpuidle governor pick the polling state on that
    CPU only. Measured (30 s at 1 kHz, 2 consumers): ticks late by more than a period 0.12-0.26 %
    with halting CPUs; 0.04-0.14 % with every CPU polling (``/dev/cpu_dma_latency`` held at 0, as
    cyclictest does), because a VM whose CPUs are all busy is throttled by its host every 100 ms;
    0.003-0.06 % with only the loop's CPU polling.

    The sysfs request is shared by all of user space and outlives the process, so the previous value
    is written back by :meth:`release` (the node's shutdown, and ``atexit``); after a ``kill -9``
    write ``0`` (no restriction) to that file by hand. Where that file cannot be written, the
    global ``/dev/cpu_dma_latency`` request is held instead (it ends with the process)."""

    def __init__(self, cpu: int, root: str = "/sys/devices/system/cpu", dev: str = "/dev/cpu_dma_latency"):
        self.cpu = cpu
        self.path = os.path.join(root, f"cpu{cpu}", "power", "pm_qos_resume_latency_us")
        self.dev = dev
        self.previous: str | None = None
        self.fd: int | None = None
        self.mode = "none"

    def acquire(self) -> str:
        """Request polling; returns what was done, for the status."""
        try:
            with open(self.path) as f:
                prev = f.read().strip()
            if prev != "n/a":
                with open(self.path, "w") as f:
                    f.write("n/a")
                self.previous = prev
                import atexit

                atexit.register(self.release)
            self.mode = (
                f"CPU {os.path.basename(os.path.dirname(os.path.dirname(self.path)))[3:]} polls when idle"
            )
            return self.mode
        except OSError:
            pass
        try:
            fd = os.open(self.dev, os.O_WRONLY)
            try:
                os.write(fd, (0).to_bytes(4, sys.byteorder, signed=True))
            except OSError:
                os.close(fd)
                raise
            self.fd = fd
            self.mode = "all CPUs poll when idle (cpu_dma_latency 0)"
        except OSError:
            self.mode = "none"
        return self.mode

    def polling(self) -> bool:
        return self.mode != "none"

    def release(self) -> None:
        if self.previous is not None:
            try:
                with open(self.path, "w") as f:
                    f.write(self.previous)
            except OSError:
                pass
            self.previous = None
        if self.fd is not None:
            try:
                os.close(self.fd)
            except OSError:
                pass
            self.fd = None
