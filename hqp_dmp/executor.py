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
        self._lists: list | None = None
        self._table: list = []
        self._handles: list = [[], [], [], []]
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
            if not ready[1]:
                return served
            for _ in self._serve(ready):
                served += 1

    def _refresh(self) -> None:
        """Rebuild the table of entities and handles, and the wait set, if the nodes' changed."""
        lists = [(list(n.timers), list(n.subscriptions), list(n.guards), list(n.services))
                 for n in self._nodes]
        if lists == self._lists:
            return
        self._lists = lists
        self._table = [tuple([(entity, entity.handle, entity.handle.pointer) for entity in group]
                             for group in groups) for groups in lists]
        self._handles = [[handle for groups in self._table for _, handle, _ in groups[kind]]
                         for kind in range(4)]
        timers, subscriptions, guards, services = (len(h) for h in self._handles)
        self._wait_set = _rclpy.WaitSet(subscriptions, guards, timers, 0, services, 0,
                                        self._context.handle)

    def _wait(self, timeout_sec: float | None,
              messages_only: bool = False) -> tuple[set, set, set, set]:
        """Wait for work; return the pointers of the ready timers, subscriptions, guards, services.

        With ``messages_only`` the wait set holds the subscriptions alone.
        """
        self._refresh()
        timers, subscriptions, guards, services = self._handles
        wait_set = self._wait_set
        wait_set.clear_entities()
        for handle in subscriptions:
            wait_set.add_subscription(handle)
        if not messages_only:
            for handle in guards:
                wait_set.add_guard_condition(handle)
            for handle in timers:
                wait_set.add_timer(handle)
            for handle in services:
                wait_set.add_service(handle)
        timeout_ns = -1 if timeout_sec is None else max(0, int(timeout_sec * 1e9))
        wait_set.wait(timeout_ns)
        self.waits += 1
        if not self._context.ok():
            raise ExternalShutdownException()
        return (set(wait_set.get_ready_entities('timer')),
                set(wait_set.get_ready_entities('subscription')),
                set(wait_set.get_ready_entities('guard_condition')),
                set(wait_set.get_ready_entities('service')))

    def _serve(self, ready: tuple[set, set, set, set]) -> Any:
        """Run the ready callbacks node by node, yielding True after each."""
        timers_ready, subs_ready, guards_ready, services_ready = ready
        if not (subs_ready or timers_ready or guards_ready or services_ready):
            return
        for timers, subscriptions, guards, services in self._table:
            for timer, handle, pointer in timers:
                # Checked again, as rclpy does: a callback before may have cancelled it.
                if pointer in timers_ready and _call(handle.is_timer_ready) is True:
                    if _call(handle.call_timer) is not _GONE:
                        timer.callback()
                    self.callbacks += 1
                    yield True
            for subscription, handle, pointer in subscriptions:
                if pointer in subs_ready:
                    taken = _call(handle.take_message, subscription.msg_type, subscription.raw)
                    if taken is not None and taken is not _GONE:
                        if subscription._callback_type is Subscription.CallbackType.MessageOnly:
                            subscription.callback(taken[0])
                        else:
                            subscription.callback(*taken)
                    self.callbacks += 1
                    yield True
            for guard, _, pointer in guards:
                if pointer in guards_ready:
                    if guard.callback is not None:
                        guard.callback()
                    self.callbacks += 1
                    yield True
            for service, handle, pointer in services:
                if pointer in services_ready:
                    taken = _call(handle.service_take_request, service.srv_type.Request)
                    if taken is not _GONE and taken[1] is not None:
                        response = service.callback(taken[0], service.srv_type.Response())
                        service.send_response(response, taken[1])
                    self.callbacks += 1
                    yield True


#: What :func:`_call` returns for an entity destroyed since the wait.
_GONE = object()


def _call(function: Callable, *args: Any) -> Any:
    """Call ``function(*args)`` on an rcl handle; ``_GONE`` if its entity is destroyed."""
    try:
        return function(*args)
    except _rclpy.InvalidHandle:
        return _GONE
