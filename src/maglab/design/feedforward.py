"""Feedforward F2 of thesis 6.75-6.76 and the pulse train I(s) of 6.83.

F2 injects into the plant input the signal whose open-loop effect on the output is ``e~(t) = e^-at - e^-bt``
for a unit step reference (6.75): ``P F2 (1/s) = 1/(s + a) - 1/(s + b)``, i.e.

    F2(s) = s (b - a) / ((s + a)(s + b) P(s))                                   (6.76)

which is improper for any plant of relative degree >= 2; it is made proper with ``(wf/(s + wf))^r``, r the
smallest order that makes it proper. Used as ``maglab.lti.Loop(feedforward=F2)``: ``y/r = F1 T + P F2 S``.
"""

from dataclasses import dataclass

import control

from maglab.design.base import as_tf, tf_to_dict
from maglab.design.bmethod import low_pass_power
from maglab.errors import DesignError
from maglab.lti import as_zpk, zpk
from maglab.validate import check_positive

OWNER = "the feedforward F2"


@dataclass(frozen=True)
class Feedforward:
    """F2 with its design values: alpha, beta and the properness filter (rad/s), its order."""

    tf: control.TransferFunction
    alpha_rad_s: float
    beta_rad_s: float
    filter_rad_s: float
    filter_order: int

    def to_dict(self):
        return {"feedforward": tf_to_dict(self.tf), "alpha_rad_s": self.alpha_rad_s, "beta_rad_s": self.beta_rad_s,
                "filter_rad_s": self.filter_rad_s, "filter_order": self.filter_order}


def pulse_train(alpha_rad_s, beta_rad_s):
    """I(s) = s/(s + alpha) - s/(s + beta) (6.83): the 'sum of frequency pulses' F2 realizes."""
    a = check_positive(alpha_rad_s, "alpha_rad_s", OWNER, DesignError)
    b = check_positive(beta_rad_s, "beta_rad_s", OWNER, DesignError)
    return zpk([0.0], [-a, -b], b - a).to_tf()


def feedforward_f2(plant, alpha_rad_s, beta_rad_s, filter_rad_s=None):
    """F2 of 6.76 for ``plant``, made proper; ``filter_rad_s`` defaults to 10 beta.

    DesignError if P has a zero in the closed right half-plane (F2 would be unstable) or alpha == beta.
    """
    a = check_positive(alpha_rad_s, "alpha_rad_s", OWNER, DesignError)
    b = check_positive(beta_rad_s, "beta_rad_s", OWNER, DesignError)
    if a == b:
        raise DesignError(f"The 'beta_rad_s' parameter of {OWNER} must differ from alpha_rad_s = {a:g}. Got {b!r}.")
    wf = 10.0 * b if filter_rad_s is None else check_positive(filter_rad_s, "filter_rad_s", OWNER, DesignError)
    p = as_zpk(as_tf(plant))
    bad = p.zeros[p.zeros.real >= 0]
    if bad.size:
        raise DesignError(f"F2 = (...)/P is unstable: the plant zero at s = {complex(bad[0]):.4g} becomes an F2 pole "
                          "in the closed right half-plane.")
    raw = zpk([0.0], [-a, -b], b - a) / p
    order = max(0, -raw.relative_degree)
    f2 = raw * low_pass_power(wf, order) if order else raw
    return Feedforward(tf=f2.to_tf(), alpha_rad_s=a, beta_rad_s=b, filter_rad_s=wf, filter_order=order)
