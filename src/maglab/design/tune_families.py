"""Design families for the batch evaluator and the tuners: parameter vector -> batched loop or controller.

Each family has ``name``, ``parameter_names`` (with units), ``plant`` (as given: a Zpk or a python-control TF), ``check(params)``,
``loop_batches(params)`` (for :mod:`maglab.lti.batch`), ``loop(row)`` and ``controller(row)`` (python-control TFs
of one candidate) and ``to_dict()``.

- :class:`MethodBFamily`: ``design.bmethod``'s loop ``J = sign Ks P2 J11 J2 J3`` built from the same factorization
  (``factor_plant``: P2 monic, the plant's own unstable pole) and the same parameter names (``ks`` = Table 4.1's
  Ks, ``loop_dc_gain`` = |J(0)|, ``omega2_rad_s``, ``k``, the static-error lag ``s1_rad_s``/``p1_rad_s``); one
  candidate's controller is ``bmethod(...)``'s, from the factors (never J/P divided as polynomials).
  :class:`MethodBStaticErrorFamily` (thesis Table 4.1: ``J = Ks (w2/(s+w2))^k / (s - a1)``; ks, omega2_rad_s, k)
  and :class:`MethodBZeroErrorFamily` (Table 4.3, eq. 4.56 and program 3: ``J = -Ks J3 J11 J2 / (1 - s/a1)``
  with the tables' Ks = loop_dc_gain; loop_dc_gain, s1_rad_s, p1_rad_s) are two of its parameter choices.
- :class:`PIDFamily`: ``C = kp + ki/s + kd s/(tf s + 1)`` on any plant (the minus sign for the maglev is in the gains).
- :class:`ControllerFamily`: any controller built by a Python function of the parameter row (built one by one,
  analysed in batch).
"""

from functools import cached_property

import numpy as np

from maglab.design.base import as_tf, polys
from maglab.design.bmethod import bmethod, bmethod_shape, ks_from_loop_dc_gain
from maglab.errors import DesignError
from maglab.lti.batch import LoopBatch, poly_mul
from maglab.lti.zpk import Zpk

_MAX_ORDER = 12


def _plant_coefficients(plant):
    """(num, den) of a Zpk, or of a plant :func:`maglab.design.base.as_tf` accepts (python-control is not loaded
    for a Zpk)."""
    num, den = plant.polynomials() if isinstance(plant, Zpk) else polys(as_tf(plant))
    return np.trim_zeros(num, "f"), np.trim_zeros(den, "f")


def _check_matrix(params, names, owner):
    """``params`` as a finite (N, p) float array, or DesignError naming the row and the parameter."""
    array = np.asarray(params, dtype=float) if not isinstance(params, np.ndarray) else params.astype(float)
    if array.ndim == 1 and array.size == len(names):
        array = array[None, :]
    if array.ndim != 2 or array.shape[1] != len(names):
        raise DesignError(f"The parameters of {owner} must be an (N, {len(names)}) array of "
                          f"({', '.join(names)}). Got shape {np.shape(params)} instead.")
    bad = np.argwhere(~np.isfinite(array))
    if bad.size:
        row, col = bad[0]
        raise DesignError(f"Row {row} of the {owner} parameters has {names[col]} = {float(array[row, col])!r}; "
                          f"it must be a finite number.")
    return array


def _require(array, mask, names, col, owner, requirement):
    bad = np.flatnonzero(~mask)
    if bad.size:
        row = bad[0]
        raise DesignError(f"Row {row} of the {owner} parameters has {names[col]} = {float(array[row, col])!r}; "
                          f"it must be {requirement}.")


def _lowpass_power(w2, k):
    """Coefficients of (s + w2)^k for a column of w2 values (k the same for all rows)."""
    out = np.ones((w2.shape[0], 1))
    for _ in range(k):
        out = poly_mul(out, np.stack([np.ones_like(w2), w2], axis=1))
    return out


class _FamilyBase:
    """Shared parts: the plant's coefficients, single-candidate TFs from the batched coefficients."""

    specifies = "loop"

    def __init__(self, plant):
        self.plant = plant
        self._pn, self._pd = _plant_coefficients(plant)

    def _batch(self, rows, num, den):
        return LoopBatch(rows=rows, num=num, den=den, specifies=self.specifies,
                         plant_num=self._pn, plant_den=self._pd)

    def _given(self, row):
        (batch,) = self.loop_batches(self.check(np.asarray(row, dtype=float)[None, :]))
        import control

        return control.tf(np.trim_zeros(batch.num[0], "f"), np.trim_zeros(batch.den[0], "f"))

    @cached_property
    def _plant_tf(self):
        return as_tf(self.plant)

    def loop(self, row):
        """The loop J(s) of one candidate (python-control TF)."""
        given = self._given(row)
        return given if self.specifies == "loop" else given * self._plant_tf

    def controller(self, row):
        """The controller C(s) of one candidate (python-control TF; C = J/P for loop-shaped families)."""
        given = self._given(row)
        return given / self._plant_tf if self.specifies == "loop" else given


def _real_poly(roots):
    return np.real(np.poly(np.asarray(roots, dtype=complex))) if len(roots) else np.array([1.0])


class MethodBFamily(_FamilyBase):
    """``design.bmethod`` with some of its parameters free: ``J = sign Ks P2 J11 J2 J3`` on ``plant``.

    ``parameter_names`` is ``("ks" or "loop_dc_gain",)`` followed by any of ``"omega2_rad_s"``, ``"k"``,
    ``"s1_rad_s"``/``"p1_rad_s"`` (together: the static-error lag J11); the others are fixed by the keyword
    arguments (``omega2_rad_s``, ``k``, ``static_error_lag``, ``leads``, ``sign``), as in :func:`bmethod`.
    """

    name = "bmethod"
    _FREE = ("omega2_rad_s", "k", "s1_rad_s", "p1_rad_s")

    def __init__(self, plant, parameter_names, *, omega2_rad_s=None, k=None, static_error_lag=None, leads=(),
                 sign=1):
        super().__init__(plant)
        names = tuple(parameter_names)
        if not names or names[0] not in ("ks", "loop_dc_gain") or any(n not in self._FREE for n in names[1:]) \
                or (("s1_rad_s" in names) != ("p1_rad_s" in names)):
            raise DesignError(f"The parameters of {self.name} must be 'ks' or 'loop_dc_gain' followed by any of "
                              f"{', '.join(self._FREE)} (s1_rad_s and p1_rad_s together). Got {names!r} instead.")
        if sign not in (1, -1):
            raise DesignError(f"The 'sign' of {self.name} must be 1 or -1. Got {sign!r} instead.")
        self.parameter_names, self.sign = names, sign
        self.fixed = {"omega2_rad_s": omega2_rad_s, "k": k, "static_error_lag": static_error_lag,
                      "leads": tuple(tuple(map(float, lead)) for lead in leads)}
        probe = {"omega2_rad_s": 1.0 if omega2_rad_s is None else omega2_rad_s,
                 "k": None if "k" in names else k, "static_error_lag": static_error_lag, "leads": leads}
        self.factors, _, _, shape_params = bmethod_shape(plant, **probe)
        if "k" not in names:
            self.fixed["k"] = shape_params["k"]
        for name in ("omega2_rad_s",):
            if name not in names and self.fixed[name] is None:
                raise DesignError(f"{self.name} needs '{name}' as a parameter or a fixed value.")
        self._ks_per_dc = ks_from_loop_dc_gain(self.factors, 1.0) if names[0] == "loop_dc_gain" else 1.0
        self._p2 = (_real_poly(self.factors.p2.zeros), _real_poly(self.factors.p2.poles))

    def check(self, params):
        array = _check_matrix(params, self.parameter_names, self.name)
        for col, name in enumerate(self.parameter_names):
            if name == "k":
                k = array[:, col]
                _require(array, (k == np.round(k)) & (k >= 1) & (k <= _MAX_ORDER), self.parameter_names, col,
                         self.name, f"an integer in [1, {_MAX_ORDER}]")
            else:
                _require(array, array[:, col] > 0, self.parameter_names, col, self.name, "> 0")
        return array

    def _column(self, params, name):
        if name in self.parameter_names:
            return params[:, self.parameter_names.index(name)]
        value = self.fixed[name]
        return np.full(params.shape[0], float(value))

    def _lag(self, params):
        if "s1_rad_s" in self.parameter_names:
            return self._column(params, "s1_rad_s"), self._column(params, "p1_rad_s")
        if self.fixed["static_error_lag"] is not None:
            s1, p1 = self.fixed["static_error_lag"]
            return np.full(params.shape[0], float(s1)), np.full(params.shape[0], float(p1))
        return None

    def loop_batches(self, params):
        ks = params[:, 0] * self._ks_per_dc
        w2, k_col = self._column(params, "omega2_rad_s"), self._column(params, "k")
        lag = self._lag(params)
        n2, d2 = self._p2
        out = []
        for k in np.unique(k_col).astype(int):
            rows = np.flatnonzero(k_col == k)
            gain = self.sign * ks[rows] * w2[rows] ** k
            num, den = np.broadcast_to(n2, (rows.size, n2.size)), poly_mul(_lowpass_power(w2[rows], k), d2)
            if lag is not None:
                s1, p1 = lag[0][rows], lag[1][rows]
                gain = gain * p1 / s1
                num = poly_mul(num, np.stack([np.ones_like(s1), s1], axis=1))
                den = poly_mul(den, np.stack([np.ones_like(p1), p1], axis=1))
            for zero, pole in self.fixed["leads"]:
                gain = gain * pole / zero
                num, den = poly_mul(num, np.array([1.0, zero])), poly_mul(den, np.array([1.0, pole]))
            out.append(self._batch(rows, gain[:, None] * num, den))
        return out

    def design(self, row, analyze=False):
        """The :func:`bmethod` Design of one candidate (same factorization, same names)."""
        row = self.check(np.asarray(row, dtype=float)[None, :])[0]
        values = dict(zip(self.parameter_names, map(float, row)))
        lag = self.fixed["static_error_lag"]
        if "s1_rad_s" in values:
            lag = (values["s1_rad_s"], values["p1_rad_s"])
        gain = {self.parameter_names[0]: values[self.parameter_names[0]]}
        return bmethod(self.plant, **gain, omega2_rad_s=values.get("omega2_rad_s", self.fixed["omega2_rad_s"]),
                       k=int(values.get("k", self.fixed["k"])), static_error_lag=lag, leads=self.fixed["leads"],
                       sign=self.sign, analyze=analyze)

    def controller(self, row):
        """The controller of one candidate: ``bmethod``'s, from the factors (python-control TF)."""
        return self.design(row).tf

    def to_dict(self):
        return {"name": self.name, "parameters": list(self.parameter_names), "sign": self.sign,
                "fixed": {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.fixed.items()},
                "unstable_poles_rad_s": [complex(p) for p in self.factors.p2.poles],
                "loop": "J = sign ks P2 J11 J2 J3 (design.bmethod; P2 monic); C = sign ks P1^-1 J11 J2 J3"}


class MethodBStaticErrorFamily(MethodBFamily):
    """Thesis Table 4.1: ``J = Ks (w2/(s+w2))^k / (s - a1)`` (a1: the plant's unstable pole); parameters
    (ks, omega2_rad_s, k)."""

    name = "bmethod-static"

    def __init__(self, plant):
        super().__init__(plant, ("ks", "omega2_rad_s", "k"))


class MethodBZeroErrorFamily(MethodBFamily):
    """Thesis Table 4.3: ``J = -Ks J3 J11 J2 / (1 - s/a1)`` with the tables' Ks = |J(0)| = loop_dc_gain; parameters
    (loop_dc_gain, s1_rad_s, p1_rad_s); J3 of fixed ``omega2_rad_s`` and ``k``, optional fixed lead (zero, pole)."""

    name = "bmethod-zero-error"

    def __init__(self, plant, omega2_rad_s=3000.0, k=3, lead=None):
        super().__init__(plant, ("loop_dc_gain", "s1_rad_s", "p1_rad_s"), omega2_rad_s=omega2_rad_s, k=k,
                         leads=() if lead is None else (lead,))


class PIDFamily(_FamilyBase):
    """``C = kp + ki/s + kd s/(tf_s s + 1)`` on ``plant``; parameters (kp, ki, kd, tf_s), tf_s >= 0."""

    name = "pid"
    parameter_names = ("kp", "ki", "kd", "tf_s")
    specifies = "controller"

    def check(self, params):
        array = _check_matrix(params, self.parameter_names, self.name)
        _require(array, array[:, 3] >= 0, self.parameter_names, 3, self.name, ">= 0")
        return array

    def loop_batches(self, params):
        out = []
        for integral in (True, False):  # without ki the common factor s is left out of C's polynomials
            rows = np.flatnonzero((params[:, 1] != 0) == integral)
            if rows.size == 0:
                continue
            kp, ki, kd, tf = params[rows].T
            if integral:
                num = np.stack([kp * tf + kd, kp + ki * tf, ki], axis=1)
                den = np.stack([tf, np.ones_like(tf), np.zeros_like(tf)], axis=1)
            else:
                num, den = np.stack([kp * tf + kd, kp], axis=1), np.stack([tf, np.ones_like(tf)], axis=1)
            out.append(self._batch(rows, num, den))
        return out

    def to_dict(self):
        return {"name": self.name, "parameters": list(self.parameter_names),
                "controller": "C = kp + ki/s + kd s/(tf_s s + 1)"}


class ControllerFamily(_FamilyBase):
    """Any controller ``builder(row) -> control.TransferFunction`` on ``plant``: built one by one, analysed in batch."""

    specifies = "controller"

    def __init__(self, plant, builder, parameter_names, name="custom"):
        super().__init__(plant)
        self.builder, self.parameter_names, self.name = builder, tuple(parameter_names), name

    def check(self, params):
        return _check_matrix(params, self.parameter_names, self.name)

    def loop_batches(self, params):
        polys = [_plant_coefficients(self.builder(row)) for row in params]
        groups = {}
        for i, (num, den) in enumerate(polys):
            groups.setdefault((num.size, den.size), []).append(i)
        return [self._batch(np.array(rows), np.array([polys[i][0] for i in rows]),
                            np.array([polys[i][1] for i in rows])) for rows in groups.values()]

    def _given(self, row):
        return self.builder(np.asarray(row, dtype=float))

    def to_dict(self):
        return {"name": self.name, "parameters": list(self.parameter_names)}
