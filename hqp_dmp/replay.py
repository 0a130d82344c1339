"""Replay a recorded run into the graph: raw messages republished with their original timing.

``hqp-dmp replay FILE [--rate R] [--topics ...] [--loop] [--clock [HZ]]``. Like ``ros2 bag
play``, each topic gets a publisher with the QoS its recorded publishers offered (so
``/robot_description`` is transient local again), and message ``i`` is sent at
``(log_time[i] - log_time[0]) / rate`` after the start, its serialized bytes untouched. With
``--clock`` the player publishes ``/clock`` itself, at ``HZ``, running through the recorded log
times (the recorded ``/clock`` is then not replayed, so there is one clock). Topics whose
message package is not installed (``/tf``: tf2_msgs) cannot be published and are skipped with a
warning; a recorder in the graph recomputes ``/tf`` from the replayed joint states anyway.
"""

import argparse
from dataclasses import dataclass
import math
import sys
import threading
import time
from typing import Any, Iterable

from builtin_interfaces.msg import Time
from dmp_generator import mcap_reader
from hqp_dmp_ros import bag_qos
from hqp_dmp_ros.recorder import import_message
from hqp_dmp_ros.spin import plain_arguments, ros_session
from rclpy.duration import Duration
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

CLOCK_TOPIC = '/clock'
# Longest sleep between two looks at the stop flag, s.
_STOP_LATENCY = 0.05


@dataclass
class PlayOptions:
    """How to play a recording.

    Attributes:
        rate: Playback speed factor (> 0).
        topics: Topics to play; all recorded ones if ``None``.
        loop: Start again at the end, until stopped.
        clock_hz: Publish ``/clock`` at this rate (Hz); ``0`` for no clock.
        wait_for_subscribers: Seconds to wait, before playing, for every publisher to be matched.
    """

    rate: float = 1.0
    topics: list[str] | None = None
    loop: bool = False
    clock_hz: float = 0.0
    wait_for_subscribers: float = 0.0


class Player(Node):
    """Publishes the messages of an MCAP recording; see :meth:`play`.

    Args:
        path: The recording.
        options: Playback options.
        **kwargs: Passed to :class:`rclpy.node.Node` (``context``...).

    Raises:
        FileNotFoundError: No such file.
        ValueError: Bad options (rate, unknown topics).
    """

    def __init__(self, path: str, options: PlayOptions | None = None, **kwargs: Any) -> None:
        self.options = options or PlayOptions()
        path = mcap_reader.resolve(path)
        if not self.options.rate > 0.0:
            raise ValueError(f'rate must be > 0, got {self.options.rate}')
        if not 0.0 <= self.options.clock_hz < math.inf:
            raise ValueError(f'clock rate must be finite and >= 0, got {self.options.clock_hz}')
        channels = {c.topic: c for c in mcap_reader.channels(path)}
        wanted = list(channels) if self.options.topics is None else list(self.options.topics)
        unknown = sorted(set(wanted) - set(channels))
        if unknown:
            raise ValueError(f'{unknown} not in {path}; it has {sorted(channels)}')
        super().__init__('replay', **kwargs)
        self.path = path
        self.coverage = mcap_reader.coverage(path)
        if not self.coverage.complete:
            self.get_logger().warning(mcap_reader.incomplete_warning(self.coverage))
        self.publishers_by_topic = {}
        for topic in wanted:
            if self.options.clock_hz and topic == CLOCK_TOPIC:
                self.get_logger().info('not replaying the recorded /clock: --clock publishes it')
                continue
            channel = channels[topic]
            try:
                msg_type = import_message(channel.type_name)
            except (ImportError, ValueError) as error:
                self.get_logger().warning(f'cannot replay {topic}: {error}')
                continue
            offers = bag_qos.from_yaml(channel.metadata.get('offered_qos_profiles', ''))
            qos = bag_qos.adapt_offer_to_recorded_offers(offers)
            self.publishers_by_topic[topic] = self.create_publisher(msg_type, topic, qos)
        self._clock_publisher = None
        if self.options.clock_hz:
            self._clock_publisher = self.create_publisher(Clock, CLOCK_TOPIC, 10)
        self.published = 0

    def wait_for_subscribers(self, timeout: float) -> bool:
        """Wait until every publisher has a subscription, at most ``timeout`` s."""
        deadline = time.monotonic() + timeout
        publishers = list(self.publishers_by_topic.values())
        if self._clock_publisher is not None:
            publishers.append(self._clock_publisher)
        while time.monotonic() < deadline and self.context.ok():
            if all(p.get_subscription_count() > 0 for p in publishers):
                return True
            time.sleep(0.02)
        return all(p.get_subscription_count() > 0 for p in publishers)

    def _publish_clock(self, log_time: int) -> None:
        stamp = Time(sec=log_time // 1_000_000_000, nanosec=log_time % 1_000_000_000)
        self._clock_publisher.publish(Clock(clock=stamp))

    def _sleep_until(self, wall: float, start_log: int, start_wall: float,
                     stop: threading.Event | None) -> None:
        period = 1.0 / self.options.clock_hz if self._clock_publisher is not None else None
        while self.context.ok() and not (stop is not None and stop.is_set()):
            now = time.monotonic()
            if period is not None and now >= self._next_clock:
                self._publish_clock(start_log + int((now - start_wall) * self.options.rate * 1e9))
                self._next_clock = max(self._next_clock + period, now)
            if now >= wall:
                return
            wake = wall if period is None else min(wall, self._next_clock)
            # Short slices: a stop request ends a long gap between two messages promptly.
            time.sleep(min(max(0.0, wake - now), _STOP_LATENCY))

    def play_once(self, stop: threading.Event | None = None) -> int:
        """Play the recording once; return the number of messages published."""
        topics: Iterable[str] = list(self.publishers_by_topic)
        start_wall = time.monotonic()
        self._next_clock = start_wall
        start_log = None
        count = 0
        for message in mcap_reader.iter_messages(self.path, topics):
            if (stop is not None and stop.is_set()) or not self.context.ok():
                break
            if start_log is None:
                start_log = message.log_time
            due = start_wall + (message.log_time - start_log) / 1e9 / self.options.rate
            self._sleep_until(due, start_log, start_wall, stop)
            if not self.context.ok() or (stop is not None and stop.is_set()):
                break
            self.publishers_by_topic[message.topic].publish(message.data)
            count += 1
            self.published += 1
        return count

    def play(self, stop: threading.Event | None = None) -> int:
        """Play (repeatedly with ``loop``) until the end, ``stop`` or shutdown.

        Returns:
            Messages published.
        """
        if self.options.wait_for_subscribers > 0.0:
            if not self.wait_for_subscribers(self.options.wait_for_subscribers):
                self.get_logger().warning('not every topic has a subscriber; playing anyway')
        total = self.play_once(stop)
        if self.options.loop and total == 0:
            # Looping over nothing would spin a core until stopped.
            self.get_logger().warning('no message to replay: not looping')
        while total and self.options.loop and self.context.ok() and not (stop and stop.is_set()):
            total += self.play_once(stop)
        self.wait_for_acknowledgements(1.0)
        return total

    def wait_for_acknowledgements(self, timeout: float) -> bool:
        """Wait until reliable subscribers have acknowledged what was published.

        Without this, the last messages die with the publishers of a player that exits.
        """
        deadline = Duration(seconds=timeout)
        return all(p.wait_for_all_acked(deadline) for p in self.publishers_by_topic.values())


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='hqp-dmp replay',
                                     description='Republish a recorded MCAP run.')
    parser.add_argument('file', help='MCAP recording, or a rosbag2 bag folder')
    parser.add_argument('--rate', type=float, default=1.0, help='speed factor (default 1)')
    parser.add_argument('--topics', nargs='+', metavar='TOPIC', help='only these topics')
    parser.add_argument('--loop', action='store_true', help='play again and again')
    parser.add_argument('--clock', type=float, nargs='?', const=100.0, default=0.0,
                        metavar='HZ', help='publish /clock (default 100 Hz when given)')
    parser.add_argument('--wait-for-subscribers', type=float, default=0.0, metavar='SECONDS',
                        help='wait up to SECONDS for every topic to have a subscriber')
    return parser


def main(argv: list[str] | None = None) -> int:
    """Play a recording; returns the exit code."""
    args = sys.argv[1:] if argv is None else list(argv)
    plain = plain_arguments('hqp-dmp replay', args)
    if plain is None:
        return 2
    options = _parser().parse_args(plain)
    play = PlayOptions(rate=options.rate, topics=options.topics, loop=options.loop,
                       clock_hz=options.clock, wait_for_subscribers=options.wait_for_subscribers)
    with ros_session(['replay'] + args, 'hqp-dmp replay') as stop:
        try:
            player = Player(options.file, play)
        except (FileNotFoundError, ValueError) as error:
            print(f'hqp-dmp replay: {error}', file=sys.stderr)
            return 2
        try:
            player.play(stop)
        finally:
            count = player.published
            player.destroy_node()
    print(f'replayed {count} messages from {options.file}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
