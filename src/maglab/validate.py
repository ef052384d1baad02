"""Parameter checks with one uniform message: "The 'mass_kg' parameter of Rig must be a float > 0. Got -1 instead."

Every check takes the error class to raise, so each layer reports with its own MaglabError subclass.
"""

import math
from numbers import Real

from maglab.errors import MaglabError


def _fail(error, name, owner, requirement, value):
    raise error(f"The '{name}' parameter of {owner} must be {requirement}. Got {value!r} instead.")


def _requirement(kind, minimum, maximum, strict_min=False, strict_max=False):
    """Text such as "a finite float > 0 and <= 1" for the error message."""
    parts = []
    if minimum is not None:
        parts.append(f"{'>' if strict_min else '>='} {minimum:g}")
    if maximum is not None:
        parts.append(f"{'<' if strict_max else '<='} {maximum:g}")
    return kind + (" " + " and ".join(parts) if parts else "")


def check_real(value, name, owner, error=MaglabError, *, minimum=None, maximum=None,
               strict_min=False, strict_max=False):
    """Return ``value`` as a finite float, or raise ``error`` naming ``name`` and ``owner``.

    ``minimum``/``maximum`` bound the value (inclusive unless ``strict_*``).
    """
    requirement = _requirement("a finite float", minimum, maximum, strict_min, strict_max)
    if isinstance(value, bool) or not isinstance(value, Real):
        _fail(error, name, owner, requirement, value)
    value = float(value)
    if not math.isfinite(value):
        _fail(error, name, owner, requirement, value)
    if minimum is not None and (value < minimum or (strict_min and value == minimum)):
        _fail(error, name, owner, requirement, value)
    if maximum is not None and (value > maximum or (strict_max and value == maximum)):
        _fail(error, name, owner, requirement, value)
    return value


def check_positive(value, name, owner, error=MaglabError):
    """Return ``value`` as a finite float > 0, or raise ``error``."""
    return check_real(value, name, owner, error, minimum=0.0, strict_min=True)


def check_int(value, name, owner, error=MaglabError, *, minimum=None, maximum=None):
    """Return ``value`` as an int within [minimum, maximum], or raise ``error``."""
    requirement = _requirement("an integer", minimum, maximum)
    if isinstance(value, bool) or not isinstance(value, int):
        _fail(error, name, owner, requirement, value)
    if (minimum is not None and value < minimum) or (maximum is not None and value > maximum):
        _fail(error, name, owner, requirement, value)
    return value


def check_choice(value, name, owner, choices, error=MaglabError):
    """Return ``value`` if it is one of ``choices``, or raise ``error`` listing them."""
    if value not in choices:
        listed = ", ".join(repr(c) for c in choices)
        _fail(error, name, owner, f"one of {listed}", value)
    return value
