"""Exports: the generated C compiled with the machine's cc equals the Python runner; JSON; text equations."""

import ctypes
import json
import re
import shutil
import subprocess
import warnings

import control
import numpy as np
import pytest

from maglab.discrete import DifferenceEquation, DifferenceEquationRunner, SamplingRuleWarning, discretize
from maglab.discrete.export import c_source, coefficients_json, difference_equations_text
from maglab.errors import DiscretizationError

s = control.tf("s")
C488 = -6100 * (1 + s / 3) / (1 + s / 0.019) * (1 + s / 70) / (1 + s / 100) * (1 / (1 + s / 3000)) ** 3 \
    * (1 + s / 31.34) * (1 + s / 181.13)
MODERATE = -20 * (s + 3) * (s + 50) / ((s + 0.5) * (s**2 + 40 * s + 900))
CC = shutil.which("cc") or shutil.which("gcc")  # the C export is tested by compiling it: a compiler is required


def quiet(*args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SamplingRuleWarning)
        return discretize(*args, **kwargs)


def build_library(deq, folder, name):
    for filename, text in c_source(deq, name).items():
        (folder / filename).write_text(text)
    lib = folder / f"lib{name}.so"
    subprocess.run([CC, "-std=c99", "-O2", "-Wall", "-Werror", "-ffp-contract=off", "-shared", "-fPIC",
                    "-o", str(lib), str(folder / f"{name}.c"), "-lm"], check=True, capture_output=True)
    library = ctypes.CDLL(str(lib))
    getattr(library, f"{name}_step").restype = ctypes.c_double
    getattr(library, f"{name}_step").argtypes = [ctypes.c_void_p, ctypes.c_double]
    return library


def run_c(library, name, nsections, e):
    state = (ctypes.c_double * (2 * max(nsections, 1)))()
    getattr(library, f"{name}_init")(ctypes.byref(state))
    step = getattr(library, f"{name}_step")
    first = np.array([step(ctypes.byref(state), float(v)) for v in e])
    getattr(library, f"{name}_reset")(ctypes.byref(state))
    second = np.array([step(ctypes.byref(state), float(v)) for v in e])
    return first, second


@pytest.mark.parametrize("method, sections, limits", [
    ("tustin", True, None),
    ("zoh-sections", True, (-8.0, 8.0)),
    ("zoh", False, [(-50, 50), (-3, 3), (-0.001, 0.002)]),
])
def test_compiled_c_equals_the_python_runner(tmp_path, method, sections, limits):
    deq = quiet(C488, 0.001, method, sections=sections, limits=limits)
    name = f"ctl_{method.replace('-', '_')}"
    library = build_library(deq, tmp_path, name)
    e = np.random.default_rng(42).normal(scale=1e-3, size=3000)
    e[1000:1100] += 0.05  # drive the limiters
    expected = DifferenceEquationRunner(deq).run(e)
    got, again = run_c(library, name, len(deq.sections), e)
    scale = np.max(np.abs(expected))
    assert np.max(np.abs(got - expected)) <= 1e-12 * scale
    assert np.array_equal(got, again)  # reset() restarts from zero state
    if limits is not None:  # the limiters act on this signal
        free = DifferenceEquationRunner(quiet(C488, 0.001, method, sections=sections)).run(e)
        assert np.max(np.abs(free - expected)) > 1e-3 * scale


def test_compiled_pure_gain_controller(tmp_path):
    deq = DifferenceEquation(0.01, -3.5, ())
    library = build_library(deq, tmp_path, "gain_only")
    got, _ = run_c(library, "gain_only", 0, [1.0, -2.0])
    assert got.tolist() == [-3.5, 7.0]


def test_limiters_engage_in_the_export_test_signal():
    deq = quiet(C488, 0.001, "zoh-sections", limits=(-8.0, 8.0))
    e = np.random.default_rng(42).normal(scale=1e-3, size=3000)
    e[1000:1100] += 0.05
    u = DifferenceEquationRunner(deq).run(e)
    assert np.max(np.abs(u)) == pytest.approx(8.0)


def test_json_coefficients_round_trip():
    deq = quiet(C488, 0.01, "tustin", limits=(-10.0, 10.0))
    data = json.loads(coefficients_json(deq, method="tustin"))
    assert data["method"] == "tustin"
    assert DifferenceEquation.from_dict(data) == deq


def test_text_equations_carry_the_coefficients():
    deq = discretize(MODERATE, 0.01, "tustin", limits=[None, (-0.5, 0.5)])
    text = difference_equations_text(deq)
    lines = text.strip().splitlines()
    assert len(lines) == 2 + len(deq.sections)
    for k, sec in enumerate(deq.sections, start=1):
        line = lines[k]
        prev = "e" if k == 1 else f"v{k - 1}"
        coefs = {}
        for match in re.finditer(r"([-+]?)\s*([0-9.]+(?:e[-+]?[0-9]+)?) (\w+)\((n(?:-\d)?)\)", line.split("=", 1)[1]):
            sign = -1.0 if match.group(1) == "-" else 1.0
            coefs[(match.group(3), match.group(4))] = sign * float(match.group(2))
        assert coefs.get((prev, "n"), 0.0) == pytest.approx(sec.b[0], rel=1e-9)
        assert coefs.get((prev, "n-1"), 0.0) == pytest.approx(sec.b[1], rel=1e-9)
        assert coefs.get((f"v{k}", "n-1"), 0.0) == pytest.approx(-sec.a[1], rel=1e-9)
        assert coefs.get((f"v{k}", "n-2"), 0.0) == pytest.approx(-sec.a[2], rel=1e-9)
        assert ("sat[" in line) == sec.limited
    assert lines[-1].startswith("u(n) = ") and float(lines[-1].split()[2]) == pytest.approx(deq.gain, rel=1e-9)


def test_c_source_rejects_a_bad_identifier():
    with pytest.raises(DiscretizationError, match="C identifier"):
        c_source(discretize(MODERATE, 0.01), "1bad-name")
