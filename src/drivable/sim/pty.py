"""A device's peer on a pseudo-terminal: what the simulated laser and servo board share. A
driver opens :attr:`PtyPeer.path` as it would the device's serial port."""

from __future__ import annotations

import contextlib
import os
import select
import shutil
import tempfile
import threading
import time
import tty


class PtyPeer:
    """Serves lines on a pty until :meth:`close`: each line the driver sends (``\\n`` ends it,
    a ``\\r`` before is dropped) goes to :meth:`_answer`, which replies with :meth:`_write`.

    :attr:`path` is a link to the pty, as udev's ``/dev/serial/by-id/...`` links are: after
    :meth:`hang_up` (a cable pulled) the link is gone, and :meth:`reopen` makes a new pty
    behind the same path (the device plugged in again)."""

    def __init__(self):
        self._dir = tempfile.mkdtemp(prefix="drivable-pty-")
        self.path = os.path.join(self._dir, "port")
        self._fd_lock = threading.RLock()
        self._closed = False
        self.hangups = 0
        self._open_pty()

    def _open_pty(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)
        tty.setraw(master)
        os.set_blocking(master, False)
        with self._fd_lock:
            self.master, self._slave = master, slave
            self.tty = os.ttyname(slave)
            self._stop = threading.Event()
        with contextlib.suppress(FileNotFoundError):
            os.unlink(self.path)
        os.symlink(self.tty, self.path)
        self._thread = threading.Thread(target=self._serve, args=(self._stop,), daemon=True)

    def start_serving(self) -> None:
        self._thread.start()

    def hang_up(self) -> None:
        """The device gone: the pty closed (a driver reading it gets an error) and the
        link removed (opening the path fails) until :meth:`reopen`."""
        with self._fd_lock:
            if self._stop.is_set():
                return
            self._stop.set()
            for fd in (self.master, self._slave):
                with contextlib.suppress(OSError):
                    os.close(fd)
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.path)
            self.hangups += 1

    def reopen(self) -> None:
        """The device back at :attr:`path` (a new pty behind it), serving from a fresh start."""
        with self._fd_lock:
            if self._closed:
                return
            self.hang_up()
            self._open_pty()
            self.start_serving()

    def close(self) -> None:
        # once only, and under the lock every read and write takes: a closed descriptor's
        # number is soon another's (the next test's pty), which nothing here may touch
        with self._fd_lock:
            self._closed = True
            self.hang_up()
        shutil.rmtree(self._dir, ignore_errors=True)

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

    def _serve(self, stop: threading.Event) -> None:
        buf = b""
        master = self.master
        while True:
            try:  # wait outside the lock; read under it, once sure the pty is still ours
                ready, _, _ = select.select([master], [], [], 0.05)
            except (OSError, ValueError):
                ready = []
            with self._fd_lock:
                if stop.is_set():
                    return
                if not ready:
                    continue
                try:
                    chunk = os.read(master, 4096)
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
