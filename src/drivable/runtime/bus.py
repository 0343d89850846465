"""The thesis' dispatcher (appendix A.1): modules, each a thread with its own queue, that
publish and subscribe to message types; the dispatcher routes every message and no module
calls another.

A module's queue is bounded for sensor data: when full, the oldest is dropped and counted
(a late scan is worth less than the newest). Requests (``Message.REQUEST``) are never dropped.
A module that raises is logged and restarted, up to ``max_restarts`` times, then stopped
with a clear message; the dispatcher and the other modules go on.
"""

from __future__ import annotations

import collections
import logging
import threading
import time

from .messages import Message, RequestFailed

log = logging.getLogger("drivable.runtime")


class Inbox:
    """A module's queue: requests first, in order; then data, in order, the oldest dropped
    beyond ``maxlen``."""

    def __init__(self, maxlen: int = 8):
        self.requests: collections.deque = collections.deque()
        self.data: collections.deque = collections.deque()
        self.maxlen = maxlen
        self.dropped = 0
        self._cond = threading.Condition()

    def put(self, message: Message) -> None:
        with self._cond:
            if message.REQUEST:
                self.requests.append(message)
            else:
                if len(self.data) >= self.maxlen:
                    self.data.popleft()
                    self.dropped += 1
                self.data.append(message)
            self._cond.notify()

    def get(self, timeout: float) -> Message | None:
        with self._cond:
            if not self.requests and not self.data:
                self._cond.wait(timeout)
            if self.requests:
                return self.requests.popleft()
            if self.data:
                return self.data.popleft()
            return None

    def __len__(self) -> int:
        return len(self.requests) + len(self.data)


class Module:
    """One module: :meth:`handle` each message it subscribed to; :meth:`tick` between them
    (every ``tick_s``); :meth:`on_start` and :meth:`on_stop` around its life."""

    subscriptions: tuple[type, ...] = ()
    tick_s: float | None = None
    queue_size = 8

    def __init__(self, name: str | None = None):
        self.name = name or type(self).__name__
        self.dispatcher: Dispatcher | None = None
        self.inbox = Inbox(self.queue_size)
        self.restarts = 0
        self.error: str | None = None
        self.current: Message | None = None  # the message being handled

    def publish(self, message: Message) -> None:
        self.dispatcher.publish(message, sender=self)

    def on_start(self) -> None:
        pass

    def on_stop(self) -> None:
        pass

    def handle(self, message: Message) -> None:
        pass

    def tick(self) -> None:
        pass

    @property
    def stopping(self) -> bool:
        return self.dispatcher is None or self.dispatcher.stopping.is_set()


class Dispatcher:
    """Starts and stops modules and routes their messages (publish-subscribe)."""

    def __init__(self, *, max_restarts: int = 3):
        self.modules: list[Module] = []
        self.routes: dict[type, list[Module]] = collections.defaultdict(list)
        self.stopping = threading.Event()
        self.max_restarts = max_restarts
        self._threads: list[threading.Thread] = []
        self.failures: list[str] = []

    def add(self, module: Module) -> Module:
        module.dispatcher = self
        self.modules.append(module)
        for kind in module.subscriptions:
            self.routes[kind].append(module)
        return module

    def publish(self, message: Message, sender: Module | None = None) -> None:
        for kind in type(message).__mro__:
            for module in self.routes.get(kind, ()):
                if module is not sender:
                    module.inbox.put(message)

    def start(self) -> None:
        for module in self.modules:
            t = threading.Thread(target=self._run, args=(module,), name=module.name, daemon=True)
            self._threads.append(t)
            t.start()

    def _run(self, module: Module) -> None:
        while not self.stopping.is_set():
            try:
                module.on_start()
                next_tick = time.monotonic()
                while not self.stopping.is_set():
                    wait = 0.05
                    if module.tick_s is not None:
                        wait = max(0.0, min(wait, next_tick - time.monotonic()))
                    message = module.inbox.get(wait)
                    if message is not None:
                        module.current = message
                        module.handle(message)
                        module.current = None
                    if module.tick_s is not None and time.monotonic() >= next_tick:
                        next_tick = time.monotonic() + module.tick_s
                        module.tick()
                break
            except Exception as exc:  # a module's fault is its own: log, restart or stop it
                module.restarts += 1
                module.error = f"{type(exc).__name__}: {exc}"
                log.debug("module %s failed", module.name, exc_info=True)  # -v shows it
                log.warning("module %s failed (%s); restarting it", module.name, module.error)
                failed, module.current = module.current, None
                if failed is not None and failed.REQUEST:  # answered, never left in silence
                    self.publish(RequestFailed(failed, module.name, module.error), sender=module)
                if module.restarts > self.max_restarts:
                    message = f"{module.name} stopped after {module.restarts} failures: {exc}"
                    self.failures.append(message)
                    log.error(message)
                    return
        try:
            module.on_stop()
        except Exception:
            log.exception("module %s failed while stopping", module.name)

    def stop(self, timeout: float = 1.0) -> bool:
        """Stop every module (each runs its ``on_stop``: the map is saved there) within
        ``timeout`` seconds; False where one did not."""
        self.stopping.set()
        deadline = time.monotonic() + timeout
        for t in self._threads:
            t.join(max(0.0, deadline - time.monotonic()))
        return not any(t.is_alive() for t in self._threads)
