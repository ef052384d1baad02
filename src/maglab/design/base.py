"""The `Design` result shared by every designer, and the checks every designer applies to its output.

Convention: unity NEGATIVE feedback on the loop ``J = C P`` (``T = J/(1+J)``). The maglev plant has a negative
DC gain, so maglab's controllers carry the minus sign (Mudry's positive-feedback PD ``Gc`` becomes ``C = -Gc``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from maglab.errors import DesignError
from maglab.lti.analysis import LoopAnalysis, analyze
from maglab.lti.loop import Loop
from maglab.lti.nyquist import nyquist_stability
from maglab.lti.text import to_expression
from maglab.lti.zpk import Zpk, as_zpk, feedback_poles
from maglab.validate import check_real

if TYPE_CHECKING:
    import control

OWNER = "the design"
# The fastest closed-loop pole a pole-placement designer accepts (rad/s): beyond it the polynomials overflow.
MAX_POLE_RAD_S = 1e6


def polys(sys):
    """(numerator, denominator) coefficient arrays of a SISO TransferFunction, leading zeros removed."""
    num, den = (np.trim_zeros(np.atleast_1d(np.asarray(p, float)), "f") for p in (sys.num[0][0], sys.den[0][0]))
    return (num if num.size else np.array([0.0])), den


def as_tf(sys, name="plant"):
    """``sys`` (TF, SS, Zpk or a number) as a SISO continuous-time python-control TransferFunction, or raise DesignError naming ``name``."""
    import control  # here: the batch tuners build on Zpk without loading python-control (start-up time)

    if isinstance(sys, (int, float)) and not isinstance(sys, bool):
        sys = control.tf([float(sys)], [1.0])
    if isinstance(sys, Zpk):
        sys = sys.to_tf()
    if isinstance(sys, control.StateSpace):
        sys = control.ss2tf(sys)
    if not isinstance(sys, control.TransferFunction):
        raise DesignError(f"The '{name}' must be a python-control TransferFunction or StateSpace. Got {type(sys).__name__} instead.")
    if sys.ninputs != 1 or sys.noutputs != 1:
        raise DesignError(f"The '{name}' must be SISO. Got {sys.noutputs} outputs and {sys.ninputs} inputs instead.")
    if sys.dt not in (0, None):
        raise DesignError(f"The '{name}' must be continuous-time. Got dt={sys.dt!r} instead.")
    num, den = polys(sys)
    num, den = np.atleast_1d(num), np.atleast_1d(den)
    if not np.all(np.isfinite(num)) or not np.all(np.isfinite(den)):
        raise DesignError(f"The '{name}' has non-finite coefficients: num={num.tolist()}, den={den.tolist()}.")
    if den.size == 0 or not np.any(den):
        raise DesignError(f"The '{name}' has a zero denominator.")
    if num.size == 0 or not np.any(num):
        raise DesignError(f"The '{name}' is identically zero; nothing can be designed for it.")
    return control.tf(num, den)


def relative_degree(sys):
    """Degree of the denominator minus degree of the numerator of a SISO TransferFunction (or a Zpk)."""
    if isinstance(sys, Zpk):
        return sys.relative_degree
    num, den = polys(sys)
    return (den.size - 1) - (num.size - 1)


def zpk_data(sys):
    """(zeros, poles, high-frequency gain) of a SISO TransferFunction: ``sys = gain prod(s-z)/prod(s-p)``."""
    num, den = polys(sys)
    return np.roots(num), np.roots(den), float(num[0] / den[0])


def closed_loop_poles(plant, controller):
    """Refined poles of the unity negative-feedback loop of ``controller * plant`` (maglab.lti's
    ``feedback_poles`` on the zpk loop J = C P; the controller alone may be improper)."""
    return feedback_poles(as_zpk(controller) * as_zpk(plant))


def check_finite_params(params, owner):
    """Every float in ``params`` must be finite: raise DesignError naming the first that is not."""
    for name, value in params.items():
        if value is None or isinstance(value, (list, tuple, dict, str)):
            continue
        check_real(value, name, owner, DesignError)


def ensure_proper(controller, name):
    """Raise DesignError if ``controller`` (a TF or Zpk) is improper (more zeros than poles)."""
    degree = controller.relative_degree if isinstance(controller, Zpk) else relative_degree(controller)
    if degree < 0:
        raise DesignError(f"The {name} controller is improper (relative degree {degree}); it cannot be realized.")


def stability_verdict(plant, controller):
    """(stable, refined closed-loop poles) of the unity negative-feedback loop: the analysis' own decision
    (Nyquist encirclement count checked against the refined poles, :func:`maglab.lti.nyquist_stability`)."""
    loop = Loop(plant=plant, controller=controller).J_zpk
    return nyquist_stability(loop).stable, feedback_poles(loop)


def ensure_stable(plant, controller, name):
    """Raise DesignError if the unity negative-feedback loop is unstable (by :func:`stability_verdict`), naming
    the worst closed-loop pole; return the refined closed-loop poles."""
    stable, poles = stability_verdict(plant, controller)
    if not stable:
        raise _unstable(name, poles)
    return poles


def _unstable(name, poles):
    poles = np.asarray(poles, dtype=complex)
    worst = poles[np.argmax(poles.real)] if poles.size else complex("nan")
    return DesignError(f"The {name} design gives an unstable closed loop: pole at s = {complex(worst):.4g}.")


def tf_to_dict(sys, factors=None):
    """Plain-data view of a SISO TransferFunction: coefficients (descending powers), zeros, poles, gain.

    ``factors`` (a Zpk of the same system) gives exact roots where the expanded polynomial would split
    repeated ones."""
    import control

    num, den = polys(sys)
    zeros, poles, gain = (factors.zeros, factors.poles, factors.gain) if factors is not None else zpk_data(sys)
    return {"num": num.tolist(), "den": den.tolist(), "zeros": list(zeros), "poles": list(poles),
            "high_frequency_gain": gain, "dc_gain": float(np.real(control.dcgain(sys)))}


@dataclass(frozen=True)
class Design:
    """A controller with the plant and specification it was designed for, and the loop analysis it achieves.

    ``controller`` is the designer's :class:`maglab.lti.Zpk` (factors, well conditioned); :attr:`tf` gives it as
    a python-control TransferFunction. ``parameters`` holds the designer's own numbers (gains, corner
    frequencies in rad/s, time constants in s); ``analysis`` is the :class:`maglab.lti.LoopAnalysis` of
    ``Loop(plant, controller, prefilter)``.
    """

    name: str
    controller: Zpk
    plant: control.TransferFunction
    spec: dict
    parameters: dict
    analysis: LoopAnalysis | None
    prefilter: control.TransferFunction | None = None
    notes: tuple = field(default=())

    @property
    def tf(self):
        """The controller as a python-control TransferFunction."""
        return self.controller.to_tf()

    @property
    def expression(self):
        """The controller as ``zpk([...], [...], k)`` text that ``maglab analyze/discretize --controller`` read."""
        return to_expression(self.controller)

    def to_dict(self):
        """Plain-data view (the ``maglab design --json`` contract)."""
        return {"name": self.name, "spec": dict(self.spec), "parameters": dict(self.parameters),
                "controller": tf_to_dict(self.tf, self.controller), "expression": self.expression,
                "plant": tf_to_dict(self.plant),
                "prefilter": None if self.prefilter is None else tf_to_dict(self.prefilter),
                "analysis": None if self.analysis is None else self.analysis.to_dict(),
                "notes": list(self.notes)}


def analyze_loop(plant, controller, prefilter=None):
    """The :class:`maglab.lti.LoopAnalysis` of the unity negative-feedback loop (prefilter on the reference).

    ``controller`` may be a TransferFunction or the designer's Zpk (better conditioned)."""
    return analyze(Loop(plant=plant, controller=controller, prefilter=prefilter))


def make_design(name, plant, controller, spec, parameters, prefilter=None, notes=(), analyze=True,
                require_proper=True):
    """Check ``controller`` (proper, closed loop stable by the analysis' verdict) and wrap it in a
    :class:`Design` with its analysis.

    ``controller`` may be a Zpk or a python-control system (kept as a Zpk); ``analyze=False`` skips the loop
    analysis (for searches that evaluate many candidates in batch) but not the stability verdict.
    """
    factors = as_zpk(controller)
    if require_proper:
        ensure_proper(factors, name)
    if analyze:
        analysis = analyze_loop(plant, factors, prefilter)
        if not analysis.closed_loop_stable:
            raise _unstable(name, analysis.closed_loop_poles)
    else:
        ensure_stable(plant, factors, name)
        analysis = None
    return Design(name=name, controller=factors, plant=plant, spec=dict(spec), parameters=dict(parameters),
                  analysis=analysis, prefilter=prefilter, notes=tuple(notes))
