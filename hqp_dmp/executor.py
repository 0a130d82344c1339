"""Executors whose callback order does not change from run to run.

``OrderedExecutor`` is rclpy's single-threaded executor with the nodes kept in the order they were
added. ``LockstepExecutor`` serves the same callbacks in the same order for a fraction of the
cost: rclpy rebuilds a wait set (a new ``rcl_wait_set_t``, a context manager entered per entity,
every QoS event handler of every publisher and subscription added and polled from Python) and a
coroutine task per callback, which made the lockstep run slower than real time; this one keeps
one wait set and calls the callbacks directly.
"""

import time
from typing import Any, Callable

from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.subscription import Subscription


class OrderedExecutor(SingleThreadedExecutor):
    """A single-threaded executor that serves its nodes in the order they were added.

    rclpy keeps an executor's nodes in a set, whose order follows memory addresses and so
    changes from run to run; with a fixed order, and Fast DDS delivering within the process
    before ``publish`` returns, the callbacks of a lockstep run happen in the same order every
    time, which makes the run reproducible.
    """

    def __init__(self, **kwargs: Any) -> None:
        """Create the executor; ``kwargs`` go to ``SingleThreadedExecutor``."""
        super().__init__(**kwargs)
        self._order: list[Node] = []

    def add_node(self, node: Node) -> bool:
        """Add ``node`` after the nodes added before it."""
        added = super().add_node(node)
        if added:
            self._order.append(node)
        return added

    def remove_node(self, node: Node) -> None:
        """Stop serving ``node``."""
        super().remove_node(node)
        if node in self._order:
            self._order.remove(node)

    def get_nodes(self) -> list[Node]:
        """Return the nodes in the order they were added."""
        with self._nodes_lock:
            return [node for node in self._order if node in self._nodes]


class LockstepExecutor:
    """Serves its nodes' callbacks in ``OrderedExecutor``'s order from one reused wait set.

    Each wait puts every timer, subscription, guard condition and service of the nodes in the
    wait set (made once, made again only when the number of entities changes) and waits; then
    the nodes are served in the order they were added, for each its ready timers (checked again
    just before the call, as rclpy does), subscriptions (one message each), guard conditions and
    services, in creation order. That is rclpy's single-threaded executor's order, so a
    lockstep run gives the same callbacks in the same order as with ``OrderedExecutor``.

    Not served: clients and waitables (QoS event handlers, actions); no node of the lockstep
    graph uses clients, and the QoS events only report incompatible QoS. Callbacks must be plain
    functions (no coroutines). Not thread-safe: spin from one thread.
    """

    def __init__(self, *, context: Context) -> None:
        """Create the executor for nodes of ``context``."""
        self._context = context
        self._nodes: list[Node] = []
        self._wait_set: Any = None
        self._sizes: tuple[int, int, int, int] | None = None
        self._work: Any = None
        self.waits = 0
        self.callbacks = 0

    def add_node(self, node: Node) -> bool:
        """Serve ``node`` after the nodes added before it; False if it is already served."""
        if node in self._nodes:
            return False
        self._nodes.append(node)
        self._work = None
        return True

    def remove_node(self, node: Node) -> None:
        """Stop serving ``node``."""
        if node in self._nodes:
            self._nodes.remove(node)
            self._work = None

    def get_nodes(self) -> list[Node]:
        """Return the nodes in the order they were added."""
        return list(self._nodes)

    def spin_once(self, timeout_sec: float | None = None) -> None:
        """Run one ready callback, waiting at most ``timeout_sec`` (None: forever) for one."""
        if self._work is not None and next(self._work, False):
            return
        self._work = self._serve(self._wait(timeout_sec))
        if not next(self._work, False):
            self._work = None

    def spin_until(self, done: Callable[[], bool], wall_timeout: float,
                   timeout_sec: float = 0.1) -> bool:
        """Run callbacks until ``done()`` (checked after each one) or the wall timeout.

        Args:
            done: the condition, e.g. the sim time reached the end.
            wall_timeout: wall seconds to give up after.
            timeout_sec: longest single wait, s (bounds the reaction to shutdown).

        Returns:
            True when ``wall_timeout`` passed first.

        Raises:
            ExternalShutdownException: the context was shut down (SIGINT).
        """
        deadline = time.monotonic() + wall_timeout
        while not done():
            self.spin_once(timeout_sec)
            if time.monotonic() > deadline:
                return True
        return False

    def drain(self) -> int:
        """Serve the messages already waiting, and those their callbacks publish; no timers.

        The lockstep runner calls this before the sim bridge's first period, so that the
        initial state is taken before that period whatever the time the graph took to build
        (which decides whether the bridge's steady-clock start timer is due already).

        Returns:
            The number of messages served.
        """
        served = 0
        while True:
            ready = self._wait(0.0, messages_only=True)
            if not ready[0]:
                return served
            for _ in self._serve(ready):
                served += 1

    def _entities(self) -> tuple[list, list, list, list]:
        subscriptions, timers, guards, services = [], [], [], []
        for node in self._nodes:
            subscriptions.extend(node.subscriptions)
            timers.extend(node.timers)
            guards.extend(node.guards)
            services.extend(node.services)
        return subscriptions, timers, guards, services

    def _wait(self, timeout_sec: float | None,
              messages_only: bool = False) -> tuple[set, set, set, set]:
        """Wait for work; returns the pointers of the ready subscriptions, timers, guards, services.

        With ``messages_only`` the wait set holds the subscriptions alone.
        """
        subscriptions, timers, guards, services = self._entities()
        sizes = (len(subscriptions), len(guards), len(timers), len(services))
        if sizes != self._sizes:
            self._wait_set = _rclpy.WaitSet(sizes[0], sizes[1], sizes[2], 0, sizes[3], 0,
                                            self._context.handle)
            self._sizes = sizes
        wait_set = self._wait_set
        wait_set.clear_entities()
        for entity in subscriptions:
            wait_set.add_subscription(entity.handle)
        if messages_only:
            guards = timers = services = []
        for entity in guards:
            wait_set.add_guard_condition(entity.handle)
        for entity in timers:
            wait_set.add_timer(entity.handle)
        for entity in services:
            wait_set.add_service(entity.handle)
        timeout_ns = -1 if timeout_sec is None else max(0, int(timeout_sec * 1e9))
        wait_set.wait(timeout_ns)
        self.waits += 1
        if not self._context.ok():
            raise ExternalShutdownException()
        return (set(wait_set.get_ready_entities('subscription')),
                set(wait_set.get_ready_entities('timer')),
                set(wait_set.get_ready_entities('guard_condition')),
                set(wait_set.get_ready_entities('service')))

    def _serve(self, ready: tuple[set, set, set, set]) -> Any:
        """Run the ready callbacks node by node, yielding True after each."""
        subs_ready, timers_ready, guards_ready, services_ready = ready
        if not (subs_ready or timers_ready or guards_ready or services_ready):
            return
        for node in list(self._nodes):
            for timer in (list(node.timers) if timers_ready else ()):
                handle = _handle(timer, timers_ready)
                if handle is not None and handle.is_timer_ready():
                    handle.call_timer()
                    timer.callback()
                    self.callbacks += 1
                    yield True
            for subscription in (list(node.subscriptions) if subs_ready else ()):
                handle = _handle(subscription, subs_ready)
                if handle is not None:
                    taken = handle.take_message(subscription.msg_type, subscription.raw)
                    if taken is not None:
                        if subscription._callback_type is Subscription.CallbackType.MessageOnly:
                            subscription.callback(taken[0])
                        else:
                            subscription.callback(*taken)
                    self.callbacks += 1
                    yield True
            for guard in (list(node.guards) if guards_ready else ()):
                if _handle(guard, guards_ready) is not None:
                    if guard.callback is not None:
                        guard.callback()
                    self.callbacks += 1
                    yield True
            for service in (list(node.services) if services_ready else ()):
                handle = _handle(service, services_ready)
                if handle is not None:
                    request, header = handle.service_take_request(service.srv_type.Request)
                    if header is not None:
                        response = service.callback(request, service.srv_type.Response())
                        service.send_response(response, header)
                    self.callbacks += 1
                    yield True


def _handle(entity: Any, ready: set) -> Any:
    """The entity's rcl handle if it is in ``ready``; None if not, or destroyed since the wait."""
    try:
        handle = entity.handle
        return handle if handle.pointer in ready else None
    except _rclpy.InvalidHandle:
        return None
