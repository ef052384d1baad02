"""One converter from user input to a system: expression text, a number, a python-control TransferFunction or
StateSpace, or a :class:`Zpk`, checked and returned as a Zpk; every problem is one ExpressionError naming the field.

Besides being finite, a system must have a size that floating point can analyse (:mod:`maglab.lti.size`).
"""

from numbers import Real

from maglab.errors import ExpressionError, MaglabError
from maglab.lti.expr import parse_expression
from maglab.lti.size import check_size
from maglab.lti.zpk import Zpk, as_zpk


def as_system(value, name):
    """The SISO continuous-time system ``value`` as a :class:`Zpk`, checked; the one entry point for user input.

    Parameters
    ----------
    value : str, float, control.TransferFunction, control.StateSpace or Zpk
        Expression text in the :mod:`maglab.lti.expr` grammar (s in rad/s), a constant gain, or a system.
    name : str
        The field the value comes from (``"--plant"``, ``"controller"``, ...), named in every error.

    Returns
    -------
    Zpk
        The system in zeros/poles/gain form (roots in rad/s).

    Raises
    ------
    ExpressionError
        When the text cannot be parsed, the value is of another type, not SISO continuous-time, not finite, or
        outside the sizes floating point analyses (see :func:`maglab.lti.size.check_size`).
    """
    if isinstance(value, str):
        try:
            system = parse_expression(value)
        except MaglabError as error:
            raise ExpressionError(f"The '{name}' expression is invalid: {error}") from None
    elif isinstance(value, Zpk) or (isinstance(value, Real) and not isinstance(value, bool)) \
            or isinstance(value, _control_systems()):
        try:
            system = as_zpk(value)
        except MaglabError as error:
            raise ExpressionError(f"The '{name}' is not a usable system: {error}") from None
    else:
        raise ExpressionError(f"The '{name}' must be an expression (text), a number, a python-control "
                              f"TransferFunction or StateSpace, or a Zpk. Got {type(value).__name__} instead.")
    check_size(system, f"The '{name}'")
    return system


def _control_systems():
    """python-control's system classes, imported only when a value is neither text, a Zpk nor a number."""
    import control

    return control.TransferFunction, control.StateSpace
