"""Cleaning roots and grouping poles and zeros into first/second-order sections.

Grouping follows the idea of scipy's ``zpk2sos(pairing="nearest")``: poles are taken in order of
closeness to the unit circle and each gets the zeros nearest to it; sections whose poles are closest to
the unit circle come last in the cascade. Unlike ``zpk2sos`` (which packs real poles two by two into
biquads and pads missing zeros with zeros at the origin, i.e. a time advance), ``fine=True`` gives one
first-order section per real pole (the thesis' decomposition, one limiter per pole) and a section with
fewer zeros than poles is a delay (b0 = 0), never an advance.
"""

import numpy as np

CLUSTER_RTOL = 1e-4  # roots closer than this (relative) are one multiple root
REAL_RTOL = 1e-9  # |imag| below this (relative) is a real root


def clean_roots(roots):
    """Roots of a real polynomial, with clusters (split multiple roots) averaged and conjugates made exact.

    A multiple root found by a polynomial root finder is split into a small cluster of relative size
    ~eps^(1/m); the cluster's mean is accurate, so clustered roots are replaced by their mean.
    """
    roots = np.asarray(roots, dtype=complex).ravel()
    n = roots.size
    label = list(range(n))

    def find(i):
        while label[i] != i:
            label[i] = label[label[i]]
            i = label[i]
        return i

    for i in range(n):
        for j in range(i + 1, n):
            scale = max(abs(roots[i]), abs(roots[j]))
            if abs(roots[i] - roots[j]) <= CLUSTER_RTOL * scale:
                label[find(i)] = find(j)
    groups = {}
    for i in range(n):
        groups.setdefault(find(i), []).append(i)
    cleaned = np.empty(n, dtype=complex)
    for members in groups.values():
        cleaned[members] = roots[members].mean()
    reals = [r.real for r in cleaned if abs(r.imag) <= REAL_RTOL * max(abs(r), 1e-300)]
    uppers = [r for r in cleaned if r.imag > REAL_RTOL * max(abs(r), 1e-300)]
    out = [complex(r) for r in sorted(reals)]
    for r in sorted(uppers, key=lambda c: (c.real, c.imag)):
        out.extend([r, r.conjugate()])
    return np.array(out, dtype=complex)


def _units(roots):
    """Split cleaned roots into units: (indices, representative) for each real root or conjugate pair."""
    units = []
    for i, r in enumerate(roots):
        if r.imag == 0.0:
            units.append(([i], r))
        elif r.imag > 0.0:
            partner = next(j for j in range(len(roots)) if roots[j] == r.conjugate() and j != i)
            units.append(([i, partner], r))
    return units


def _distance(unit_a, unit_b):
    return abs(unit_a[1] - unit_b[1])


def group_roots(zeros_z, poles_z, fine=True):
    """Group z-domain zeros and poles (cleaned, conjugate-exact) into sections.

    Returns a list of ``(zero_indices, pole_indices)``, ordered for the cascade (poles closest to the
    unit circle last). Each group has 1 or 2 poles and at most as many zeros. ``fine=True``: one section
    per real pole or complex pole pair (real poles are paired only to host a complex zero pair);
    ``fine=False``: as few sections as possible (real poles packed two by two, at most one first-order).
    Requires ``len(zeros_z) <= len(poles_z)``.
    """
    zeros_z = np.asarray(zeros_z, dtype=complex)
    poles_z = np.asarray(poles_z, dtype=complex)
    if zeros_z.size > poles_z.size:
        raise ValueError("more zeros than poles")
    pole_units = sorted(_units(poles_z), key=lambda u: abs(1.0 - abs(u[1])))
    zero_units = _units(zeros_z)
    complex_zero_units = [u for u in zero_units if len(u[0]) == 2]
    real_zero_units = [u for u in zero_units if len(u[0]) == 1]

    # 1. Pole structure.
    pairs = [u for u in pole_units if len(u[0]) == 2]
    real_poles = [u for u in pole_units if len(u[0]) == 1]
    sections = [{"poles": [u], "zeros": []} for u in pairs]
    needed = max(0, len(complex_zero_units) - len(pairs)) if fine else len(real_poles) // 2
    # pair real poles (most critical first, each with its nearest remaining real pole)
    remaining = list(real_poles)
    for _ in range(needed):
        first = remaining.pop(0)
        second = min(remaining, key=lambda u: _distance(u, first))
        remaining.remove(second)
        sections.append({"poles": [first, second], "zeros": []})
    sections.extend({"poles": [u], "zeros": []} for u in remaining)

    def order(section):
        return sum(len(u[0]) for u in section["poles"])

    def capacity(section):
        return order(section) - sum(len(u[0]) for u in section["zeros"])

    def closeness(section):
        return min(abs(1.0 - abs(u[1])) for u in section["poles"])

    def nearness(section, zero_unit):
        return min(_distance(zero_unit, u) for u in section["poles"])

    # 2. Complex zero pairs go to empty second-order sections, most critical zero pair first.
    for zu in sorted(complex_zero_units, key=lambda u: abs(1.0 - abs(u[1]))):
        hosts = [s for s in sections if order(s) == 2 and capacity(s) == 2]
        host = min(hosts, key=lambda s: nearness(s, zu))
        host["zeros"].append(zu)
    # 3. Real zeros: sections in order of closeness to the unit circle take their nearest zeros.
    free = list(real_zero_units)
    for section in sorted(sections, key=closeness):
        while free and capacity(section) > 0:
            zu = min(free, key=lambda u: nearness(section, u))
            free.remove(zu)
            section["zeros"].append(zu)
    assert not free
    sections.sort(key=closeness, reverse=True)
    return [([i for u in s["zeros"] for i in u[0]], [i for u in s["poles"] for i in u[0]]) for s in sections]
