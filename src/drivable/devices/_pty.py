"""A device's peer on a pseudo-terminal: what the simulated laser and servo board share. A
driver opens :attr:`PtyPeer.path` as it would the device's serial port."""

from __future__ import annotations

import contextlib
import os
import select
import threading
import time
import tty


class PtyPeer:
    """Serves lines on a pty until :meth:`close`: each line the driver sends (``\\n`` ends it,
    a ``\\r`` before is dropped) goes to :meth:`_answer`, which replies with :meth:`_write`."""

    def __init__(self):
        self.master, slave = os.openpty()
        tty.setraw(slave)
        tty.setraw(self.master)
        os.set_blocking(self.master, False)
        self.path = os.ttyname(slave)
        self._slave = slave
        self._stop = threading.Event()
        self._fd_lock = threading.RLock()
        self._thread = threading.Thread(target=self._serve, daemon=True)

    def start_serving(self) -> None:
        self._thread.start()

    def close(self) -> None:
        # once only, and under the lock every read and write takes: a closed descriptor's
        # number is soon another's (the next test's pty), which nothing here may touch
        with self._fd_lock:
            if self._stop.is_set():
                return
            self._stop.set()
            for fd in (self.master, self._slave):
                with contextlib.suppress(OSError):
                    os.close(fd)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _write(self, data: bytes) -> None:
        # non-blocking, the lock held only for each attempt: with nobody reading, a full pty
        # must not keep close() (Ctrl-C) waiting
        view = memoryview(data)
        while view:
            with self._fd_lock:
                if self._stop.is_set():
                    return
                try:
                    view = view[os.write(self.master, view) :]
                    continue
                except BlockingIOError:
                    pass
                except OSError:
                    self._stop.set()
                    return
            time.sleep(0.0005)

    def _serve(self) -> None:
        buf = b""
        while True:
            try:  # wait outside the lock; read under it, once sure the pty is still ours
                ready, _, _ = select.select([self.master], [], [], 0.05)
            except (OSError, ValueError):
                ready = []
            with self._fd_lock:
                if self._stop.is_set():
                    return
                if not ready:
                    continue
                try:
                    chunk = os.read(self.master, 4096)
                except BlockingIOError:
                    continue
                except OSError:
                    return
            if not chunk:
                return
            buf += chunk
            while b"\n" in buf:
                line, buf = buf.split(b"\n", 1)
                self._answer(line.rstrip(b"\r"))

    def _answer(self, line: bytes) -> None:
        raise NotImplementedError
