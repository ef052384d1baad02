"""Start-up time: a command imports only what it uses, and `maglab tune` on its default plant never loads
python-control, matplotlib or scipy.optimize (docs/benchmarks.md, the tune benchmark); the lazy package namespaces
keep their names."""

import json
import subprocess
import sys

import numpy as np

HEAVY = ("control", "matplotlib", "scipy.optimize", "scipy.signal", "scipy.stats", "pandas", "pyarrow")


def _modules_after(code):
    """The HEAVY modules loaded by a fresh interpreter after running ``code``."""
    probe = f"{code}\nimport json, sys\nprint(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def test_tune_on_the_default_plant_loads_no_heavy_module():
    code = ("from maglab.cli.main import main\n"
            "status = main(['tune', 'bmethod-static', '--param', 'ks=100:50:300', '--param', 'omega2_rad_s=500:500:2000',"
            " '--param', 'k=3', '--quiet'])\nassert status == 0, status")
    assert _modules_after(code) == []


def test_package_namespaces_load_nothing_heavy_until_a_name_is_used():
    assert _modules_after("import maglab.lti, maglab.design, maglab.cli.main") == []
    assert "control" in _modules_after("from maglab.design import pd\npd")  # a designer needs python-control


def test_lazy_names_win_over_their_submodules():
    import maglab.design
    import maglab.design.pd  # the import system binds the submodule; the export must stay
    import maglab.lti
    import maglab.lti.zpk
    from maglab.design import pd
    from maglab.lti import zpk

    assert callable(pd) and pd is maglab.design.pd and pd.__module__ == "maglab.design.pd"
    assert callable(zpk) and zpk is maglab.lti.zpk
    assert set(maglab.lti.__all__) <= set(dir(maglab.lti))


def test_a_family_on_the_zpk_plant_equals_the_family_on_its_transfer_function():
    from maglab.design.thesis import thesis_plant, thesis_plant_zpk
    from maglab.design.tune_families import MethodBStaticErrorFamily
    from maglab.lti.batch import evaluate

    rows = np.array([[ks, w2, 3.0] for ks in (150.0, 270.0) for w2 in (800.0, 2000.0)])
    on_zpk = evaluate(MethodBStaticErrorFamily(thesis_plant_zpk(6)), rows)
    on_tf = evaluate(MethodBStaticErrorFamily(thesis_plant(6)), rows)
    assert on_zpk.stable.tolist() == on_tf.stable.tolist() and on_zpk.stable.any()
    for name, values in on_tf.to_dict().items():  # a peak's time is located to 1e-10 of the response's span
        np.testing.assert_allclose(getattr(on_zpk, name), values, rtol=1e-8 if name == "peak_time_s" else 1e-10,
                                   err_msg=name)
