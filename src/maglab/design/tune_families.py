"""Design families for the batch evaluator and the tuners: parameter vector -> batched loop or controller.

Each family has ``name``, ``parameter_names`` (with units), ``plant`` (python-control TF), ``check(params)``,
``loop_batches(params)`` (for :mod:`maglab.lti.batch`), ``loop(row)`` and ``controller(row)`` (python-control TFs
of one candidate) and ``to_dict()``.

- :class:`MethodBStaticErrorFamily`, thesis Table 4.1: ``J = Ks (w2/(s+w2))^k / (s - a1)``, ``C = J/P``.
- :class:`MethodBZeroErrorFamily`, thesis Table 4.3 (eq. 4.56 and program 3): ``J = -Ks J3 J11 J2 / (1 - s/a1)``
  with ``J11 = (1 + s/s1)/(1 + s/p1)`` (no ``s1/p1`` factor: that is what reproduces Table 4.3), ``J3`` of fixed
  ``w2``, ``k`` and an optional fixed lead ``J2 = (1 + s/s2)/(1 + s/p2)``.
- :class:`PIDFamily`: ``C = kp + ki/s + kd s/(tf s + 1)`` on any plant (the minus sign for the maglev is in the gains).
- :class:`ControllerFamily`: any controller built by a Python function of the parameter row (built one by one,
  analysed in batch).
"""

import control
import numpy as np

from maglab.errors import DesignError
from maglab.lti.batch import LoopBatch, poly_mul

#: The McGill plant at z0 = 6 mm (thesis eq. 3.61), driver input (V) -> gap (m): gain and poles.
#: The thesis' rounded unstable pole used in its loops J (Table 4.1, programs 1-3).
THESIS_A1 = 30.51
_MAX_ORDER = 12


def _plant_coefficients(plant):
    if not isinstance(plant, control.TransferFunction) or plant.ninputs != 1 or plant.noutputs != 1:
        raise DesignError(f"The 'plant' of a design family must be a SISO control.TransferFunction. Got {plant!r}.")
    num, den = (np.atleast_1d(np.squeeze(np.asarray(c, dtype=float))) for c in control.tfdata(plant))
    return np.trim_zeros(num, "f"), np.trim_zeros(den, "f")


def _unstable_real_pole(plant):
    poles = plant.poles()
    unstable = poles[poles.real > 0]
    if unstable.size != 1 or abs(unstable[0].imag) > 1e-9 * abs(unstable[0]):
        raise DesignError(f"This Method B family needs a plant with exactly one real unstable pole. "
                          f"Got poles {np.round(poles, 6).tolist()} instead.")
    return float(unstable[0].real)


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
        return control.tf(np.trim_zeros(batch.num[0], "f"), np.trim_zeros(batch.den[0], "f"))

    def loop(self, row):
        """The loop J(s) of one candidate (python-control TF)."""
        given = self._given(row)
        return given if self.specifies == "loop" else given * self.plant

    def controller(self, row):
        """The controller C(s) of one candidate (python-control TF; C = J/P for loop-shaped families)."""
        given = self._given(row)
        return given / self.plant if self.specifies == "loop" else given


class MethodBStaticErrorFamily(_FamilyBase):
    """Thesis Table 4.1: ``J = Ks (w2/(s+w2))^k / (s - a1)``; parameters (ks, w2_rad_per_s, k).

    ``a1`` defaults to the plant's unstable pole (then ``C = J/P = Ks J3 / P1`` is internally stable); the thesis
    uses the rounded 30.51 (:data:`THESIS_A1`), which leaves a near-cancellation of the plant's pole in ``C``.
    """

    name = "bmethod-static"
    parameter_names = ("ks", "w2_rad_per_s", "k")

    def __init__(self, plant, a1=None):
        super().__init__(plant)
        self.a1 = _unstable_real_pole(plant) if a1 is None else float(a1)

    def check(self, params):
        array = _check_matrix(params, self.parameter_names, self.name)
        _require(array, array[:, 1] > 0, self.parameter_names, 1, self.name, "> 0")
        k = array[:, 2]
        _require(array, (k == np.round(k)) & (k >= 1) & (k <= _MAX_ORDER), self.parameter_names, 2, self.name,
                 f"an integer in [1, {_MAX_ORDER}]")
        return array

    def loop_batches(self, params):
        out = []
        for k in np.unique(params[:, 2]).astype(int):
            rows = np.flatnonzero(params[:, 2] == k)
            ks, w2 = params[rows, 0], params[rows, 1]
            den = poly_mul(_lowpass_power(w2, k), np.array([1.0, -self.a1]))
            out.append(self._batch(rows, (ks * w2 ** k)[:, None], den))
        return out

    def to_dict(self):
        return {"name": self.name, "parameters": list(self.parameter_names), "a1_rad_per_s": self.a1,
                "loop": "J = ks (w2/(s+w2))^k / (s - a1); C = J/P"}


class MethodBZeroErrorFamily(_FamilyBase):
    """Thesis Table 4.3: ``J = -Ks J3 J11 J2 / (1 - s/a1)``; parameters (ks, s1_rad_per_s, p1_rad_per_s)."""

    name = "bmethod-zero-error"
    parameter_names = ("ks", "s1_rad_per_s", "p1_rad_per_s")

    def __init__(self, plant, a1=None, w2_rad_per_s=3000.0, k=3, lead=None):
        super().__init__(plant)
        self.a1 = _unstable_real_pole(plant) if a1 is None else float(a1)
        self.w2_rad_per_s, self.k = float(w2_rad_per_s), int(k)
        if self.w2_rad_per_s <= 0 or not 1 <= self.k <= _MAX_ORDER:
            raise DesignError(f"{self.name} needs w2_rad_per_s > 0 and k in [1, {_MAX_ORDER}]. "
                              f"Got w2_rad_per_s={w2_rad_per_s!r}, k={k!r} instead.")
        self.lead = None if lead is None else (float(lead[0]), float(lead[1]))
        if self.lead is not None and min(self.lead) <= 0:
            raise DesignError(f"The lead (s2, p2) of {self.name} must be two positive corners. Got {lead!r}.")

    def check(self, params):
        array = _check_matrix(params, self.parameter_names, self.name)
        for col in (1, 2):
            _require(array, array[:, col] > 0, self.parameter_names, col, self.name, "> 0")
        return array

    def loop_batches(self, params):
        ks, s1, p1 = params[:, 0], params[:, 1], params[:, 2]
        w2, k = np.full_like(ks, self.w2_rad_per_s), self.k
        gain = ks * self.a1 * w2 ** k * p1 / s1
        num = poly_mul(gain[:, None], np.stack([np.ones_like(s1), s1], axis=1))
        den = poly_mul(poly_mul(_lowpass_power(w2, k), np.stack([np.ones_like(p1), p1], axis=1)),
                       np.array([1.0, -self.a1]))
        if self.lead is not None:
            s2, p2 = self.lead
            num, den = poly_mul(num, np.array([p2 / s2, p2])), poly_mul(den, np.array([1.0, p2]))
        return [self._batch(np.arange(params.shape[0]), num, den)]

    def to_dict(self):
        return {"name": self.name, "parameters": list(self.parameter_names), "a1_rad_per_s": self.a1,
                "w2_rad_per_s": self.w2_rad_per_s, "k": self.k,
                "lead_rad_per_s": None if self.lead is None else list(self.lead),
                "loop": "J = -ks J3 J11 J2 / (1 - s/a1), J11 = (1 + s/s1)/(1 + s/p1); C = J/P"}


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
