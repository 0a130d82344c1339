"""QoS profiles as rosbag2 stores them, and rosbag2's rules for adapting to them.

A channel's ``offered_qos_profiles`` metadata is the YAML that rosbag2 (Jazzy, bag format
version 9) writes with yaml-cpp: a sequence with one map per publisher, policies spelt as the
rmw short names (``keep_last``, ``reliable``, ``transient_local``, ``automatic``), durations as
``sec``/``nsec``. Older bags (version <= 8) used the enum integers; :func:`from_yaml` reads both.
"""

from typing import Iterable

from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy
from rclpy.qos import HistoryPolicy
from rclpy.qos import LivelinessPolicy
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy
import yaml

_POLICIES = (
    ('history', HistoryPolicy),
    ('reliability', ReliabilityPolicy),
    ('durability', DurabilityPolicy),
    ('liveliness', LivelinessPolicy),
)
_DURATIONS = ('deadline', 'lifespan', 'liveliness_lease_duration')
_ORDER = ('history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan', 'liveliness',
          'liveliness_lease_duration', 'avoid_ros_namespace_conventions')
DEFAULT_DEPTH = 10
# How the rmw reports an offered profile's unset durations ("infinite").
_INFINITE = Duration(nanoseconds=(1 << 63) - 1)


def _duration_fields(duration: Duration) -> tuple[int, int]:
    nanoseconds = duration.nanoseconds
    return nanoseconds // 1_000_000_000, nanoseconds % 1_000_000_000


def profile_to_dict(profile: QoSProfile) -> dict:
    """Return a QoS profile as the plain mapping rosbag2 serializes (policy short names)."""
    values = {
        'history': profile.history.name.lower(),
        'depth': int(profile.depth),
        'reliability': profile.reliability.name.lower(),
        'durability': profile.durability.name.lower(),
        'liveliness': profile.liveliness.name.lower(),
        'avoid_ros_namespace_conventions': bool(profile.avoid_ros_namespace_conventions),
    }
    for key in _DURATIONS:
        sec, nsec = _duration_fields(getattr(profile, key))
        values[key] = {'sec': sec, 'nsec': nsec}
    return {key: values[key] for key in _ORDER}


def discovered_offer(reliability: ReliabilityPolicy = ReliabilityPolicy.RELIABLE,
                     durability: DurabilityPolicy = DurabilityPolicy.VOLATILE) -> QoSProfile:
    """Return an offered profile as graph discovery reports it (so as rosbag2 records it).

    Discovery does not carry history and depth (``unknown``, 0); unset deadline, lifespan and
    lease are infinite, liveliness automatic.
    """
    return QoSProfile(history=HistoryPolicy.UNKNOWN, depth=0, reliability=reliability,
                      durability=durability, deadline=_INFINITE, lifespan=_INFINITE,
                      liveliness=LivelinessPolicy.AUTOMATIC,
                      liveliness_lease_duration=_INFINITE)


def to_yaml(profiles: Iterable[QoSProfile]) -> str:
    """Serialize QoS profiles exactly as rosbag2's ``serialize_rclcpp_qos_vector`` (yaml-cpp).

    Args:
        profiles: The publishers' offered profiles.

    Returns:
        The YAML text; ``''`` for no profiles (what rosbag2 stores then).
    """
    items = []
    for profile in profiles:
        values = profile_to_dict(profile)
        lines = []
        for key in _ORDER:
            value = values[key]
            if isinstance(value, dict):
                lines += [f'{key}:', f'  sec: {value["sec"]}', f'  nsec: {value["nsec"]}']
            elif isinstance(value, bool):
                lines.append(f'{key}: {"true" if value else "false"}')
            else:
                lines.append(f'{key}: {value}')
        items.append('- ' + '\n  '.join(lines))
    return '\n'.join(items)


def _policy(enum: type, value: object):
    if isinstance(value, int):
        return enum(value)
    try:
        return enum[str(value).upper()]
    except KeyError:
        raise ValueError(f'unknown {enum.__name__} {value!r}') from None


def from_yaml(text: str) -> list[QoSProfile]:
    """Parse ``offered_qos_profiles`` (version 9 strings or older integers).

    Raises:
        ValueError: The text is not a list of QoS mappings.
    """
    if not text.strip():
        return []
    items = yaml.safe_load(text)
    if not isinstance(items, list) or not all(isinstance(item, dict) for item in items):
        raise ValueError(f'offered_qos_profiles is not a YAML list of mappings: {text!r}')
    profiles = []
    for item in items:
        kwargs = {key: _policy(enum, item[key]) for key, enum in _POLICIES if key in item}
        for key in _DURATIONS:
            if key in item:
                value = item[key]
                kwargs[key] = Duration(seconds=int(value['sec']),
                                       nanoseconds=int(value['nsec']))
        kwargs['depth'] = int(item.get('depth', 0))
        if 'avoid_ros_namespace_conventions' in item:
            kwargs['avoid_ros_namespace_conventions'] = bool(
                item['avoid_ros_namespace_conventions'])
        profiles.append(QoSProfile(**kwargs))
    return profiles


def adapt_request_to_offers(offers: Iterable[QoSProfile], depth: int = 100) -> QoSProfile:
    """Choose a subscription QoS compatible with every publisher, as rosbag2 record does.

    Reliable only if all publishers are reliable, transient local only if all are.

    Args:
        offers: The publishers' offered profiles.
        depth: Keep-last depth of the subscription.
    """
    offers = list(offers)
    reliable = bool(offers) and all(
        p.reliability == ReliabilityPolicy.RELIABLE for p in offers)
    latched = bool(offers) and all(
        p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offers)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def adapt_offer_to_recorded_offers(recorded: Iterable[QoSProfile],
                                   depth: int = DEFAULT_DEPTH) -> QoSProfile:
    """Choose a publisher QoS for playback from the recorded offers, as rosbag2 play does.

    If all recorded profiles agree on the policies that matter for compatibility, that profile
    is offered with a keep-last history; otherwise (or with none recorded) the default.
    """
    recorded = list(recorded)
    default = QoSProfile(depth=depth)
    if not recorded:
        return default
    first = recorded[0]
    keys = ('reliability', 'durability', 'deadline', 'liveliness', 'liveliness_lease_duration')
    if any(getattr(p, k) != getattr(first, k) for p in recorded[1:] for k in keys):
        return default
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=first.reliability,
        durability=first.durability, deadline=first.deadline, lifespan=first.lifespan,
        liveliness=first.liveliness, liveliness_lease_duration=first.liveliness_lease_duration,
        avoid_ros_namespace_conventions=first.avoid_ros_namespace_conventions)
