"""The one rule for a positive parameter (gains, periods, distances): finite and > 0.

3-vectors have theirs in ``hqp_controller.vector3.as_point``.
"""

import math


def positive(value: float, what: str, infinite: bool = False) -> float:
    """Return ``value`` as a float that is > 0 and finite.

    Args:
        value: the number.
        what: name used in the error message.
        infinite: also accept +inf (a bound that then bounds nothing, e.g. a speed limit).

    Raises:
        ValueError: on NaN, values <= 0, and on +inf unless ``infinite``.
    """
    value = float(value)
    if not value > 0.0 or (value == math.inf and not infinite):
        bound = '> 0' if infinite else 'finite and > 0'
        raise ValueError(f'{what} must be {bound}, got {value!r}')
    return value
