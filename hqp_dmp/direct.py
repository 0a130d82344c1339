"""DIRECT mode: the lockstep graph in one process, stepped by one loop, messages in memory.

``hqp-dmp run --direct`` (``run(..., direct=True)``) builds the same node classes as the DDS
lockstep (the sim bridge, the controller, the DMP generator, the scenario user, the run monitor
and the recorder) but hands their messages over in memory and serves their callbacks from one
loop, without an executor and without a DDS round trip. It is meant for campaigns: the DDS
lockstep (``hqp_dmp.executor.LockstepExecutor``) stays the reference, and ``test_direct_mode``
shows that both give bit-identical commands.

How the nodes are wired, with no change to their classes: each one is built as a subclass
(:func:`direct_class`) whose ``create_publisher`` and ``create_subscription`` (rclpy's public
``Node`` API, which every node, its ``TimeSource`` included, goes through) still create the real
rclpy entities (so graph queries such as ``count_publishers`` answer as in the DDS graph) and
also register them with a :class:`Bus`. A publisher's ``publish`` is replaced by the bus's: the
message is queued at once, as Fast DDS does within a process, for every subscription of the topic
whose QoS matches (keep-last depth, reliability and durability as DDS applies them; a
transient-local publisher's last messages go to a transient-local subscription made later). The
same message object goes to every subscriber (no copy): subscribers must not change what they
receive, and a publisher must not change a message it published before the next control cycle
(every message of the lockstep graph is taken within its cycle). Raw subscriptions (the
recorder's) get the CDR bytes, serialized once per message by ``rmw_serialize``, and the message
info with the publish time as source timestamp, so the recorder writes the messages of the DDS
graph through the same MCAP writer (``rmw_serialize`` sizes its buffer by an estimate, which can
leave up to a few bytes after the CDR data that a DDS take does not have; CDR readers ignore
them). A callback with a ``direct_convert`` attribute (a function of the message, the same
function object for every callback that reads the same thing) gets what that function returns
instead, computed once per publication for all such callbacks: the controller's and the DMP
node's ``/obstacles`` readers both take ``conversions.marker_records`` of one MarkerArray,
which their own paths (the CDR reader, the tracker's ``apply``) give them on DDS, without a
serialization or a second conversion per message.

The real entities stay discoverable: a direct run in another process on the same
``ROS_DOMAIN_ID`` shows up in this one's graph queries (the controller then reports other
publishers on its command topic in ``/hqp/status``), though no message crosses. Give parallel
campaign processes a domain each.

Sim time: the sim bridge publishes ``/clock`` on the bus like any topic; the ``TimeSource`` of each
node with ``use_sim_time`` receives it and sets the ROS time override of the node's clocks, so
their rcl timers on sim time become ready exactly as they do in the DDS graph.

The loop (:class:`DirectLoop`) reproduces what ``rclpy``'s single-threaded executor does with the
nodes in a fixed order: one *pass* takes a snapshot of what is ready (timers whose rcl timer is
ready, subscriptions with a queued message), then serves the nodes in order, for each its ready
timers, then its ready subscriptions one message each, in creation order. A message published
during a pass is served in the next one, as a message that arrives after ``rcl_wait`` is. When
nothing is ready (before the sim bridge's first period, which its steady-clock timer starts), the
loop sleeps until the next wall-clock timer is due. Guard conditions, services, clients and QoS
events are not served (no node of the lockstep graph on sim time uses the first three; the last
only report incompatible QoS, which the bus does not model beyond refusing to deliver); a node
with a guard condition is refused with a clear error rather than run differently.

Every run makes its own ``Bus`` and loop; nothing is kept between runs.
"""

from collections import deque
import functools
import inspect
import time
from typing import Any, Callable

from rclpy.clock import ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.subscription import Subscription

#: Longest sleep when nothing is ready, s: bounds the reaction to a wall-clock timer.
IDLE_SLEEP = 0.01


class Inbox:
    """The queue of one subscription: what the bus delivered and the callback has not taken.

    Attributes:
        subscription: the rclpy subscription (its callback, type, QoS, ``raw`` flag).
        queue: messages (or CDR bytes when raw) with their message info, oldest first; keeps the
            subscription's keep-last depth like the DDS history.
        with_info: the callback takes ``(message, info)``.
        raw: the callback takes CDR bytes (``create_subscription(..., raw=True)``).
        callback: the subscription's callback.
        msg_type: the message class.
        convert: the callback's ``direct_convert`` (what it takes instead of the message), or
            None.
    """

    __slots__ = ('subscription', 'queue', 'with_info', 'raw', 'callback', 'msg_type',
                 'convert')

    def __init__(self, subscription: Subscription) -> None:
        """Make an empty queue for ``subscription``."""
        self.subscription = subscription
        qos = subscription.qos_profile
        keep_all = qos.history == HistoryPolicy.KEEP_ALL or qos.depth <= 0
        self.queue: deque = deque(maxlen=None if keep_all else qos.depth)
        self.with_info = takes_info(subscription.callback)
        self.raw = bool(subscription.raw)
        self.callback = subscription.callback
        self.msg_type = subscription.msg_type
        self.convert: Callable[[Any], Any] | None = getattr(self.callback, 'direct_convert',
                                                            None)

    def take(self) -> None:
        """Run the callback on the oldest queued message (there must be one)."""
        message, info = self.queue.popleft()
        if self.convert is not None:
            if isinstance(message, Publication):
                message = message.converted(self.convert)
            else:
                if isinstance(message, bytes):
                    message = deserialize_message(message, self.msg_type)
                message = self.convert(message)
        elif self.raw:
            if not isinstance(message, bytes):
                message = serialize_message(message)
        elif isinstance(message, bytes):
            message = deserialize_message(message, self.msg_type)
        if self.with_info:
            self.callback(message, info)
        else:
            self.callback(message)


class Publication:
    """One published message queued for the callbacks with a ``direct_convert``.

    Each conversion is computed at the first take that asks for it, and the later takes of the
    same publication share it (the message itself is never changed, as every subscriber of the
    bus gets the same object anyway).
    """

    __slots__ = ('message', '_converted')

    def __init__(self, message: Any) -> None:
        """Hold ``message``, nothing converted yet."""
        self.message = message
        self._converted: dict[Callable[[Any], Any], Any] = {}

    def converted(self, convert: Callable[[Any], Any]) -> Any:
        """Return ``convert(message)``, computed once."""
        try:
            return self._converted[convert]
        except KeyError:
            value = self._converted[convert] = convert(self.message)
            return value


def takes_info(callback: Callable) -> bool:
    """Whether ``callback`` wants the message info too (rclpy's rule: one argument or two)."""
    try:
        inspect.signature(callback).bind(object())
    except TypeError:
        return True
    return False


def _matches(offered: QoSProfile, requested: QoSProfile) -> bool:
    """Whether DDS would match a publisher offering ``offered`` with a reader ``requested``."""
    return _policies_match((offered.reliability, offered.durability),
                           (requested.reliability, requested.durability))


def _policies_match(offered: tuple, requested: tuple) -> bool:
    """:func:`_matches` on (reliability, durability) pairs."""
    if requested[0] == ReliabilityPolicy.RELIABLE and offered[0] == ReliabilityPolicy.BEST_EFFORT:
        return False
    return not (requested[1] == DurabilityPolicy.TRANSIENT_LOCAL
                and offered[1] != DurabilityPolicy.TRANSIENT_LOCAL)


class Bus:
    """Topics in memory: routes each publication to the inboxes of its topic's subscriptions."""

    def __init__(self) -> None:
        """Make a bus with no topics."""
        self._inboxes: dict[str, list[tuple[Inbox, tuple]]] = {}
        self._latched: dict[str, list[tuple[Publisher, deque]]] = {}
        self._by_node: dict[int, list[Inbox]] = {}
        self.published = 0

    def inboxes(self, node: Node) -> list[Inbox]:
        """Return the inboxes of ``node``'s subscriptions, in creation order (the executor's)."""
        return self._by_node.get(id(node), [])

    def add_publisher(self, publisher: Publisher) -> None:
        """Send what ``publisher`` publishes through the bus instead of DDS."""
        topic = publisher.topic_name
        qos = publisher.qos_profile
        history = None
        if qos.durability == DurabilityPolicy.TRANSIENT_LOCAL:
            history = deque(maxlen=max(1, qos.depth))
            self._latched.setdefault(topic, []).append((publisher, history))
        routes = self._inboxes.setdefault(topic, [])
        # QoS policies are rclpy properties: read once here, not on every publication.
        offered = (qos.reliability, qos.durability)
        msg_type = publisher.msg_type

        def publish(msg: Any) -> None:
            if not isinstance(msg, (msg_type, bytes)):
                raise TypeError(f'Expected {msg_type}, got {type(msg)}')
            now = time.time_ns()
            info = {'source_timestamp': now, 'received_timestamp': now,
                    'publication_sequence_number': self.published,
                    'reception_sequence_number': self.published}
            self.published += 1
            if history is not None:
                history.append((msg, info))
            data = shared = None
            for inbox, requested in routes:
                if not _policies_match(offered, requested):
                    continue
                if inbox.convert is not None and not isinstance(msg, bytes):
                    shared = Publication(msg) if shared is None else shared
                    inbox.queue.append((shared, info))
                elif inbox.raw and not isinstance(msg, bytes):
                    # Serialized once, at publish time, as DDS does.
                    data = serialize_message(msg) if data is None else data
                    inbox.queue.append((data, info))
                else:
                    inbox.queue.append((msg, info))

        publisher.publish = publish

    def add_subscription(self, node: Node, subscription: Subscription) -> None:
        """Queue the topic's publications for ``subscription`` (``node``'s) from now on."""
        topic = subscription.topic_name
        inbox = Inbox(subscription)
        requested = subscription.qos_profile
        self._inboxes.setdefault(topic, []).append(
            (inbox, (requested.reliability, requested.durability)))
        self._by_node.setdefault(id(node), []).append(inbox)
        if requested.durability == DurabilityPolicy.TRANSIENT_LOCAL:
            for publisher, history in self._latched.get(topic, []):
                if _matches(publisher.qos_profile, requested):
                    inbox.queue.extend(history)

    def remove_subscription(self, node: Node, subscription: Subscription) -> None:
        """Stop queueing for ``subscription``."""
        for routes in self._inboxes.values():
            routes[:] = [r for r in routes if r[0].subscription is not subscription]
        inboxes = self._by_node.get(id(node), [])
        inboxes[:] = [i for i in inboxes if i.subscription is not subscription]


class InMemory:
    """Mixin for a ``Node`` class: its publishers and subscriptions go through a :class:`Bus`.

    Use :func:`direct_class` rather than this class directly. The bus is given as the keyword
    ``bus`` and is set before ``Node.__init__``, since a node publishes and subscribes (its
    ``TimeSource``'s ``/clock``) while it is being built.
    """

    def __init__(self, *args: Any, bus: Bus, **kwargs: Any) -> None:
        """Build the node on ``bus``; the other arguments go to the node class."""
        self._direct_bus = bus
        super().__init__(*args, **kwargs)

    def create_publisher(self, *args: Any, **kwargs: Any) -> Publisher:
        """Create the rclpy publisher and have it publish on the bus."""
        publisher = super().create_publisher(*args, **kwargs)
        self._direct_bus.add_publisher(publisher)
        return publisher

    def create_subscription(self, *args: Any, **kwargs: Any) -> Subscription:
        """Create the rclpy subscription and register it with the bus."""
        subscription = super().create_subscription(*args, **kwargs)
        self._direct_bus.add_subscription(self, subscription)
        return subscription

    def destroy_subscription(self, subscription: Subscription) -> bool:
        """Unregister ``subscription`` from the bus and destroy it."""
        self._direct_bus.remove_subscription(self, subscription)
        return super().destroy_subscription(subscription)


@functools.cache
def direct_class(cls: type) -> type:
    """Return ``cls`` (a ``Node`` subclass) with :class:`InMemory` mixed in (built once)."""
    if not issubclass(cls, Node):
        raise TypeError(f'{cls.__name__} is not an rclpy Node class')
    return type(f'Direct{cls.__name__}', (InMemory, cls), {
        '__doc__': f'{cls.__name__} on an in-memory bus (hqp_dmp.direct).'})


class DirectLoop:
    """Serves the callbacks of nodes on one :class:`Bus` in a fixed node order (module doc).

    Attributes:
        clock: what ``node_time`` is measured with (wall time, ``time.perf_counter``, unless a
            benchmark sets ``time.thread_time`` on the class to split the CPU time).
    """

    clock: Callable[[], float] = staticmethod(time.perf_counter)

    def __init__(self, bus: Bus, nodes: list[Node]) -> None:
        """Serve ``nodes`` (in this order) whose entities are on ``bus``.

        Raises:
            ValueError: a node has a guard condition, which this loop does not serve.
        """
        for node in nodes:
            if any(True for _ in node.guards):
                raise ValueError(f'direct mode does not serve guard conditions (node '
                                 f'{node.get_name()!r} has one)')
        self._bus = bus
        self._nodes = list(nodes)
        self._contexts = {id(node.context): node.context for node in nodes}.values()
        self.passes = 0
        self.callbacks = 0
        self._names = [node.get_name() for node in nodes]
        #: Seconds of ``clock`` spent in each node's callbacks (its code and its publishing), by
        #: name.
        self.node_time = dict.fromkeys(self._names, 0.0)

    def spin_until(self, done: Callable[[], bool], wall_timeout: float) -> bool:
        """Serve callbacks until ``done()`` (checked after each one) or the wall timeout.

        Returns:
            True when ``wall_timeout`` wall seconds passed first.

        Raises:
            ExternalShutdownException: a node's context was shut down (SIGINT), as rclpy's
                executors do.
        """
        deadline = time.monotonic() + wall_timeout
        while not done():
            if not all(context.ok() for context in self._contexts):
                raise ExternalShutdownException()
            if not self._pass(done):
                if time.monotonic() > deadline:
                    return True
                self._sleep_until_timer()
            elif time.monotonic() > deadline:
                return True
        return False

    def drain(self) -> int:
        """Serve the messages already queued, and those their callbacks publish; no timers.

        As ``LockstepExecutor.drain``: the initial state is taken before the first period.

        Returns:
            The number of messages served.
        """
        before = self.callbacks
        while self._pass(lambda: False, with_timers=False):
            pass
        return self.callbacks - before

    def _pass(self, done: Callable[[], bool], with_timers: bool = True) -> bool:
        """One executor wait and its dispatch; returns whether anything was ready."""
        bus = self._bus
        snapshot = []
        for node, name in zip(self._nodes, self._names):
            timers = [t for t in node.timers if t.handle.is_timer_ready()] if with_timers else []
            inboxes = [i for i in bus.inboxes(node) if i.queue]
            if timers or inboxes:
                snapshot.append((name, timers, inboxes))
        if not snapshot:
            return False
        self.passes += 1
        clock = self.clock
        node_time = self.node_time
        for name, timers, inboxes in snapshot:
            for timer in timers:
                handle = timer.handle
                # Checked again, as the executor does: a callback may have cancelled it.
                if handle.is_timer_ready():
                    started = clock()
                    handle.call_timer()
                    timer.callback()
                    node_time[name] += clock() - started
                    self.callbacks += 1
                    if done():
                        return True
            for inbox in inboxes:
                started = clock()
                inbox.take()
                node_time[name] += clock() - started
                self.callbacks += 1
                if done():
                    return True
        return True

    def _sleep_until_timer(self) -> None:
        """Sleep until the next wall-clock timer is due (at most ``IDLE_SLEEP``)."""
        wait = IDLE_SLEEP
        for node in self._nodes:
            for timer in node.timers:
                if timer.clock.clock_type != ClockType.ROS_TIME and not timer.is_canceled():
                    left = timer.time_until_next_call()
                    if left is not None:
                        wait = min(wait, max(0.0, left * 1e-9))
        time.sleep(wait)
