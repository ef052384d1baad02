"""Transfer functions back to text that :func:`maglab.lti.parse_lti` reads: ``zpk([zeros], [poles], gain)``."""

import numpy as np

from maglab.lti.zpk import as_zpk


def _number(value):
    value = complex(value)
    if value.imag == 0.0:
        return repr(float(value.real))
    return f"({value.real!r}{value.imag:+.17g}j)"


def to_expression(sys):
    """``zpk([...], [...], k)`` text of a SISO system, full precision (repr of every float), parse-able again."""
    zpk_ = as_zpk(sys)
    zeros = ", ".join(_number(z) for z in np.sort_complex(zpk_.zeros))
    poles = ", ".join(_number(p) for p in np.sort_complex(zpk_.poles))
    return f"zpk([{zeros}], [{poles}], {float(np.real(zpk_.gain))!r})"
