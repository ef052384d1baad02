"""The `Design` result shared by every designer, and the checks every designer applies to its output.

Convention: unity NEGATIVE feedback on the loop ``J = C P`` (``T = J/(1+J)``). The maglev plant has a negative
DC gain, so maglab's controllers carry the minus sign (Mudry's positive-feedback PD ``Gc`` becomes ``C = -Gc``).
"""

from dataclasses import dataclass, field

import control
import numpy as np

from maglab.errors import DesignError
from maglab.lti import Loop, LoopAnalysis, Zpk, analyze
from maglab.validate import check_real

OWNER = "the design"


def polys(sys):
    """(numerator, denominator) coefficient arrays of a SISO TransferFunction, leading zeros removed."""
    num, den = (np.trim_zeros(np.atleast_1d(np.asarray(p, float)), "f") for p in (sys.num[0][0], sys.den[0][0]))
    return (num if num.size else np.array([0.0])), den


def as_tf(sys, name="plant"):
    """``sys`` as a SISO continuous-time python-control TransferFunction, or raise DesignError naming ``name``."""
    if isinstance(sys, (int, float)) and not isinstance(sys, bool):
        sys = control.tf([float(sys)], [1.0])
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
    """Degree of the denominator minus degree of the numerator of a SISO TransferFunction."""
    num, den = polys(sys)
    return (den.size - 1) - (num.size - 1)


def zpk_data(sys):
    """(zeros, poles, high-frequency gain) of a SISO TransferFunction: ``sys = gain prod(s-z)/prod(s-p)``."""
    num, den = polys(sys)
    return np.roots(num), np.roots(den), float(num[0] / den[0])


def closed_loop_poles(plant, controller):
    """Poles of the unity negative-feedback loop of ``controller * plant`` (eigenvalues of a state-space model;
    roots of the characteristic polynomial when the controller alone is improper)."""
    if relative_degree(controller) < 0:
        (nc, dc), (npl, dp) = (polys(x) for x in (controller, plant))
        return np.roots(np.polyadd(np.polymul(dc, dp), np.polymul(nc, npl)))
    loop = control.ss(controller) * control.ss(plant)
    closed = control.feedback(loop, 1)
    return np.linalg.eigvals(closed.A) if closed.nstates else np.array([])


def check_finite_params(params, owner):
    """Every float in ``params`` must be finite: raise DesignError naming the first that is not."""
    for name, value in params.items():
        if value is None or isinstance(value, (list, tuple, dict, str)):
            continue
        check_real(value, name, owner, DesignError)


def ensure_proper(controller, name):
    """Raise DesignError if ``controller`` is improper (more zeros than poles)."""
    degree = relative_degree(controller)
    if degree < 0:
        raise DesignError(f"The {name} controller is improper (relative degree {degree}); it cannot be realized.")


def ensure_stable(plant, controller, name):
    """Raise DesignError if the unity negative-feedback loop is unstable, naming the worst closed-loop pole."""
    poles = closed_loop_poles(plant, controller)
    if poles.size and np.max(poles.real) >= 0:
        worst = poles[np.argmax(poles.real)]
        raise DesignError(f"The {name} design gives an unstable closed loop: pole at s = {complex(worst):.4g}.")
    return poles


def tf_to_dict(sys, factors=None):
    """Plain-data view of a SISO TransferFunction: coefficients (descending powers), zeros, poles, gain.

    ``factors`` (a Zpk of the same system) gives exact roots where the expanded polynomial would split
    repeated ones."""
    num, den = polys(sys)
    zeros, poles, gain = (factors.zeros, factors.poles, factors.gain) if factors is not None else zpk_data(sys)
    return {"num": num.tolist(), "den": den.tolist(), "zeros": list(zeros), "poles": list(poles),
            "high_frequency_gain": gain, "dc_gain": float(np.real(control.dcgain(sys)))}


@dataclass(frozen=True)
class Design:
    """A controller with the plant and specification it was designed for, and the loop analysis it achieves.

    ``parameters`` holds the designer's own numbers (gains, corner frequencies in rad/s, time constants in s);
    ``analysis`` is the :class:`maglab.lti.LoopAnalysis` of ``Loop(plant, controller, prefilter)``.
    """

    name: str
    controller: control.TransferFunction
    plant: control.TransferFunction
    spec: dict
    parameters: dict
    analysis: LoopAnalysis | None
    prefilter: control.TransferFunction | None = None
    notes: tuple = field(default=())
    controller_zpk: Zpk | None = field(default=None, repr=False, compare=False)

    def to_dict(self):
        """Plain-data view (the ``maglab design --json`` contract)."""
        return {"name": self.name, "spec": dict(self.spec), "parameters": dict(self.parameters),
                "controller": tf_to_dict(self.controller, self.controller_zpk), "plant": tf_to_dict(self.plant),
                "prefilter": None if self.prefilter is None else tf_to_dict(self.prefilter),
                "analysis": None if self.analysis is None else self.analysis.to_dict(),
                "notes": list(self.notes)}


def analyze_loop(plant, controller, prefilter=None):
    """The :class:`maglab.lti.LoopAnalysis` of the unity negative-feedback loop (prefilter on the reference).

    ``controller`` may be a TransferFunction or the designer's Zpk (better conditioned)."""
    return analyze(Loop(plant=plant, controller=controller, prefilter=prefilter))


def make_design(name, plant, controller, spec, parameters, prefilter=None, notes=(), analyze=True,
                require_proper=True):
    """Check ``controller`` (proper, closed loop stable) and wrap it in a :class:`Design` with its analysis.

    ``controller`` may be a Zpk (kept as ``controller_zpk``, exported as a TransferFunction); ``analyze=False``
    skips the loop analysis (for searches that evaluate many candidates in batch).
    """
    factors = controller if isinstance(controller, Zpk) else None
    controller = factors.to_tf() if factors is not None else controller
    if require_proper:
        ensure_proper(controller, name)
    ensure_stable(plant, controller, name)
    analysis = analyze_loop(plant, factors if factors is not None else controller, prefilter) if analyze else None
    return Design(name=name, controller=controller, plant=plant, spec=dict(spec), parameters=dict(parameters),
                  analysis=analysis, prefilter=prefilter, notes=tuple(notes), controller_zpk=factors)
