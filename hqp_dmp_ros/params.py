"""Parameter declaration and validation shared by the controller, DMP and sim-bridge nodes.

Each node lists its parameters once as :class:`Param` specs. :func:`declare` declares them with
a ``ParameterDescriptor`` (description, range, read-only flag) and installs one
``add_on_set_parameters_callback`` that refuses out-of-range, non-finite, wrong-type or
not-allowed values at run time, so the old value is kept, as in the ros2/demos nodes.
``use_sim_time`` is read-only after start too: switched at run time on a machine without
``/clock`` the node clock would stop, and the watchdog with it.

:class:`GuardedParameterService` replaces rclpy's parameter services (create the node with
``start_parameter_services=False``): a request rclpy cannot parse (a ``value.type`` of 10 or 200
raises ``ValueError`` inside rclpy's service and ends the node) and a request for an undeclared
name (the empty name included, which rclpy would declare) are refused with a reason and counted.
"""

from dataclasses import dataclass, replace
import math
from typing import Callable, Mapping, Sequence

from hqp_controller.robot_description import DEFAULT_ROBOT, load, RobotDescription
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import SetParametersResult
from rclpy.exceptions import ParameterNotDeclaredException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_service import ParameterService

ParamValue = bool | int | float | str | list
#: Parameters rclpy declares itself that may only be set at start.
FIXED_AT_START = ('use_sim_time',)


@dataclass(frozen=True)
class Param:
    """One node parameter: its default, meaning and admissible values.

    Attributes:
        name: parameter name.
        default: default value; its Python type fixes the ROS parameter type (write ``5.0`` for a
            double, a list of floats for a double array).
        description: what it means, with units.
        low: inclusive lower bound for int/float values (and for each element of a float list).
        high: inclusive upper bound, likewise.
        choices: allowed values of a string parameter.
        read_only: whether it may only be set at start (from a params file or overrides).
        length: required length of a list parameter, ``None`` for any length.
    """

    name: str
    default: ParamValue
    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] | None = None
    read_only: bool = False
    length: int | None = None

    def descriptor(self) -> ParameterDescriptor:
        """Build the ROS descriptor shown by ``ros2 param describe``."""
        text = self.description
        if self.choices:
            text += ' One of: ' + ', '.join(self.choices) + '.'
        if self.length is not None:
            text += f' {self.length} elements.'
        descriptor = ParameterDescriptor(description=text, read_only=self.read_only)
        if self.low is not None and self.high is not None:
            if isinstance(self.default, bool):
                pass
            elif isinstance(self.default, int):
                descriptor.integer_range = [IntegerRange(
                    from_value=int(self.low), to_value=int(self.high), step=1)]
            elif isinstance(self.default, float):
                descriptor.floating_point_range = [FloatingPointRange(
                    from_value=float(self.low), to_value=float(self.high), step=0.0)]
        return descriptor

    def check(self, value: object) -> str | None:
        """Explain why ``value`` is not admissible, or return ``None`` when it is.

        Args:
            value: a candidate value as rclpy delivers it (lists may arrive as arrays).

        Returns:
            A reason naming the parameter, or ``None``.
        """
        expected = type(self.default)
        if isinstance(self.default, list):
            if isinstance(value, (str, bytes)) or not hasattr(value, '__len__'):
                return f'{self.name} must be a list, got {value!r}'
            items = list(value)
            if self.length is not None and len(items) != self.length:
                return f'{self.name} needs {self.length} elements, got {len(items)}'
            if self.default and isinstance(self.default[0], str):
                if not all(isinstance(item, str) for item in items):
                    return f'{self.name} must be a list of strings, got {value!r}'
                return None
            for item in items:
                reason = self._check_number(item)
                if reason:
                    return reason
            return None
        if isinstance(value, bool) != isinstance(self.default, bool) or not isinstance(
                value, expected):
            return f'{self.name} must be of type {expected.__name__}, got {value!r}'
        if self.choices is not None and value not in self.choices:
            return f'{self.name} must be one of {", ".join(self.choices)}, got {value!r}'
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return self._check_number(value)
        return None

    def _check_number(self, value: object) -> str | None:
        try:
            number = float(value)
        except (TypeError, ValueError):
            return f'{self.name} must be numeric, got {value!r}'
        if not math.isfinite(number):
            return f'{self.name} must be finite, got {value!r}'
        if self.low is not None and number < self.low:
            return f'{self.name} must be >= {self.low}, got {value!r}'
        if self.high is not None and number > self.high:
            return f'{self.name} must be <= {self.high}, got {value!r}'
        return None


def declare(node: Node, specs: Sequence[Param],
            extra_check: Callable[[dict[str, object]], str | None] | None = None,
            on_refused: Callable[[str], None] | None = None) -> dict[str, object]:
    """Declare ``specs`` on ``node`` and refuse inadmissible values set later.

    Args:
        node: the node to declare on.
        specs: the node's parameters.
        extra_check: optional cross-parameter check given the would-be values of all
            parameters; returns a reason to refuse, or ``None``.
        on_refused: optional callback given the reason of every refused change at run time
            (e.g. to count them in a status topic), including those rclpy refuses itself from
            the descriptor (read-only, out of range) before ``on_set`` would see them.

    Returns:
        The values in effect after declaration (defaults or overrides), by name.

    Raises:
        ValueError: when an override given at start is not admissible.
    """
    by_name = {spec.name: spec for spec in specs}
    values: dict[str, object] = {}
    for spec in specs:
        value = node.declare_parameter(spec.name, spec.default, spec.descriptor()).value
        reason = spec.check(value)
        if reason:
            raise ValueError(f'{node.get_name()}: {reason}')
        values[spec.name] = value
    if extra_check is not None:
        reason = extra_check(dict(values))
        if reason:
            raise ValueError(f'{node.get_name()}: {reason}')

    checks = _ChangeChecks(node, by_name, extra_check, on_refused)
    node.add_on_set_parameters_callback(checks.on_set)
    if on_refused is not None:
        node.add_pre_set_parameters_callback(checks.count_refusals)
    return values


class _ChangeChecks:
    """The callbacks of :func:`declare` that refuse and count inadmissible changes at run time."""

    def __init__(self, node: Node, by_name: dict[str, Param],
                 extra_check: Callable[[dict[str, object]], str | None] | None,
                 on_refused: Callable[[str], None] | None) -> None:
        self.node = node
        self.by_name = by_name
        self.extra_check = extra_check
        self.on_refused = on_refused

    def _refuse(self, reason: str) -> SetParametersResult:
        self.node.get_logger().warning(f'refused parameter change: {reason}')
        return SetParametersResult(successful=False, reason=reason)

    def count_refusals(self, parameters: list[Parameter]) -> list[Parameter]:
        """Count every change that will be refused, rclpy's own refusals included."""
        for parameter in parameters:
            if parameter.name in FIXED_AT_START:
                self.on_refused(f'{parameter.name} is read-only after start')
                continue
            spec = self.by_name.get(parameter.name)
            if spec is None:
                continue
            reason = f'{spec.name} is read-only' if spec.read_only else spec.check(
                parameter.value)
            if reason:
                self.on_refused(reason)
        return parameters

    def on_set(self, parameters: list[Parameter]) -> SetParametersResult:
        """Refuse a change that a parameter's spec or the cross-parameter check refuses."""
        proposed = {name: self.node.get_parameter(name).value for name in self.by_name}
        for parameter in parameters:
            if parameter.name in FIXED_AT_START:
                return self._refuse(f'{parameter.name} is read-only after start')
            spec = self.by_name.get(parameter.name)
            if spec is None:
                continue
            reason = spec.check(parameter.value)
            if reason is None:
                proposed[parameter.name] = parameter.value
                continue
            return self._refuse(reason)
        if self.extra_check is not None:
            reason = self.extra_check(proposed)
            if reason:
                if self.on_refused is not None:
                    self.on_refused(reason)
                return self._refuse(reason)
        return SetParametersResult(successful=True)


#: The arm, declared first by every node: other parameters' defaults come from its description.
ROBOT_PARAMETERS = (
    Param('robot', DEFAULT_ROBOT, 'The arm: ur10, ur5, ur3, panda (example-robot-data), or a '
          'URDF path (then tool_frame is needed); joint names, limits and link capsules come '
          'from it (hqp_controller.robot_description).', read_only=True),
    Param('tool_frame', '', "The controlled frame, a URDF link; '' for the robot's default "
          '(tool0 on the URs, panda_hand_tcp on the Panda).', read_only=True),
)


def declare_robot(node: Node) -> RobotDescription:
    """Declare ``ROBOT_PARAMETERS`` on ``node`` and return the arm they name.

    Raises:
        ValueError: an unknown robot or a URDF path without a tool frame, naming the node.
    """
    chosen = declare(node, ROBOT_PARAMETERS)
    try:
        return load(str(chosen['robot']), str(chosen['tool_frame']) or None)
    except ValueError as error:
        raise ValueError(f'{node.get_name()}: {error}') from None


def with_defaults(specs: Sequence[Param], defaults: Mapping[str, object]) -> tuple[Param, ...]:
    """Return ``specs`` with some defaults replaced (lists also fix the length), e.g. per robot."""
    result = []
    for spec in specs:
        if spec.name in defaults:
            value = defaults[spec.name]
            length = len(value) if isinstance(value, list) else spec.length
            spec = replace(spec, default=value, length=length)
        result.append(spec)
    return tuple(result)


class GuardedParameterService(ParameterService):
    """rclpy's six parameter services, refusing what rclpy's would die on (see the module).

    Args:
        node: a node created with ``start_parameter_services=False``.
        on_refused: optional callback given ``(counter, reason)`` for each refused parameter of
            a request: ``malformed_parameter_requests`` (cannot be read as a parameter) or
            ``unknown_parameters`` (not declared).
    """

    def __init__(self, node: Node, on_refused: Callable[[str, str], None] | None = None
                 ) -> None:
        self._on_refused = on_refused
        super().__init__(node)

    def _refused(self, counter: str, reason: str) -> SetParametersResult:
        node = self._get_node()
        node.get_logger().warning(f'refused parameter request: {reason}',
                                  throttle_duration_sec=1.0)
        if self._on_refused is not None:
            self._on_refused(counter, reason)
        return SetParametersResult(successful=False, reason=reason)

    def _set(self, messages: Sequence) -> SetParametersResult:
        try:
            parameters = [Parameter.from_parameter_msg(m) for m in messages]
        except (ValueError, TypeError, AttributeError) as error:
            return self._refused('malformed_parameter_requests',
                                 f'unreadable parameter: {type(error).__name__}: {error}')
        # rclpy's own check misses an empty name (it tests the names' truth) and would declare
        # it; it also names no parameter in its message.
        unknown = [p.name for p in parameters if not self._get_node().has_parameter(p.name)]
        if unknown:
            return self._refused('unknown_parameters', f'not declared: {unknown}')
        try:
            return self._get_node().set_parameters_atomically(parameters)
        except ParameterNotDeclaredException as error:
            return self._refused('unknown_parameters', f'not declared: {error}')
        except (ValueError, TypeError) as error:
            return self._refused('malformed_parameter_requests',
                                 f'{type(error).__name__}: {error}')

    def _set_parameters_callback(self, request: object, response: object) -> object:
        for message in request.parameters:
            response.results.append(self._set([message]))
        return response

    def _set_parameters_atomically_callback(self, request: object, response: object) -> object:
        response.result = self._set(request.parameters)
        return response


def values(node: Node, specs: Sequence[Param]) -> dict[str, object]:
    """Read the current values of ``specs`` from ``node``.

    Args:
        node: a node on which ``specs`` were declared.
        specs: the parameters to read.

    Returns:
        Current values by name (arrays as lists).
    """
    result: dict[str, object] = {}
    for spec in specs:
        value = node.get_parameter(spec.name).value
        result[spec.name] = list(value) if isinstance(spec.default, list) else value
    return result


def override_list(overrides: dict[str, object] | None) -> list[Parameter]:
    """Turn a plain mapping into ``parameter_overrides`` for a Node constructor.

    Args:
        overrides: name → value; ints given for doubles stay ints, so write floats.

    Returns:
        rclpy parameters.
    """
    return [Parameter(name, value=value) for name, value in (overrides or {}).items()]
