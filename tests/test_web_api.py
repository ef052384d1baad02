"""The designer's JSON API and server without a browser: the same numbers as maglab analyze, errors with their
field and the CLI's message, the token and host checks, export reloaded by maglab analyze, store/compare."""

import argparse
import base64
import contextlib
import http.client
import io
import json
import subprocess
import sys
import time
import urllib.parse

import numpy as np
import pytest

from maglab.cli.designer_cmd import session_from_args
from maglab.cli.main import main
from maglab.design.auto import _FAMILIES as AUTO_FAMILIES
from maglab.design.auto import auto_design, plant_scales
from maglab.design.bmethod import bmethod
from maglab.errors import DesignError
from maglab.lti import Loop, as_system
from maglab.lti.step import step_response
from maglab.lti.zpk import as_zpk
from maglab.plant import linearize
from maglab.report.twin import twin_scenario
from maglab.rig import load_rig
from maglab.sim.simulator import simulate
from maglab.web.api import DesignerSession, FieldError
from maglab.web.families import build_design
from maglab.web.tune import AUTO_KINDS, start_point
from tests.conftest import designer_server

THESIS_PLANT = "zpk([], [30.51, -31.34, -184.38], -7817.5)"
TABLE41 = {"ks": 80, "omega2_rad_s": 490, "k": 3}
REQUEST = {"plant": {"expression": THESIS_PLANT}, "family": "bmethod", "params": TABLE41}


def cli_json(*argv):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(list(argv)) == 0
    return json.loads(out.getvalue())


def cli_error(*argv):
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert main(list(argv)) == 2
    return err.getvalue().strip()


@pytest.fixture(scope="module")
def session():
    return DesignerSession(load_rig("mcgill-2015"))


def test_table41_metrics_are_maglab_analyze_s(session):
    result = session.evaluate(REQUEST)
    ref = cli_json("analyze", "--plant", THESIS_PLANT, "--loop", "80*(490/(s+490))^3/(s-30.51)", "--json")
    m = result["metrics"]
    for key in ("settling_time_s", "overshoot_pct", "rise_time_s", "peak_time_s", "final_value"):
        assert m[key] == pytest.approx(ref["step"][key], rel=1e-6)
    for key in ("phase_margin_deg", "gain_margin_db", "Ms_db", "Mt_db", "w_c_rad_s"):
        assert m[key] == pytest.approx(ref["margins"][key], rel=1e-6)
    assert m["hinf"] == pytest.approx(ref["controller"]["hinf"], rel=1e-6)
    # GUIDE: ts ~ 34.6 ms (2 %), 1.8 %, PM ~ 42 deg, Ms ~ 4.3 dB, Cmax ~ 981.5
    assert m["settling_time_s"] == pytest.approx(0.0346, abs=2e-4)
    assert m["hinf"] == pytest.approx(981.5, rel=1e-3)
    assert result["ks_range"][0][0] == pytest.approx(30.51, rel=1e-6)


def test_curves_have_the_requested_sizes_and_match_the_marker(session):
    result = session.evaluate({**REQUEST, "frequency_points": 1000, "step_points": 2000, "marker_w_rad_s": 150.0})
    assert len(result["frequency"]["w_rad_s"]) == 1000 and len(result["step"]["t_s"]) == 2000
    p, c = as_system(THESIS_PLANT, "p"), as_system(result["expression"], "c")
    j = complex(c.freqresp([150.0])[0] * p.freqresp([150.0])[0])
    assert result["metrics"]["S_abs"] == pytest.approx(abs(1 / (1 + j)), rel=1e-9)
    assert result["metrics"]["T_abs"] == pytest.approx(abs(j / (1 + j)), rel=1e-9)
    assert result["step"]["sampled"]["t_s"][1] == pytest.approx(0.01)


@pytest.mark.parametrize("change, field", [
    ({"plant": {"expression": "exp(s)"}}, "plant_expression"),
    ({"params": {**TABLE41, "ks": -1}}, "ks"),
    ({"params": {**TABLE41, "ks": 1000}}, "ks"),
    ({"params": {**TABLE41, "k": 2.5}}, "k"),
    ({"plant": {"rig": "mcgill-2015", "z0_m": 1.0}}, "z0_m"),
    ({"period_s": "x"}, "period_s"),
    ({"family": "lqr"}, "family"),
    ({"step_m": -1.0}, "step_m"),
    ({"marker_w_rad_s": 0}, "marker_w_rad_s"),
])
def test_errors_name_their_field(session, change, field):
    with pytest.raises(FieldError) as info:
        session.evaluate({**REQUEST, **change})
    assert info.value.field == field


def test_error_text_is_the_cli_s(session):
    bad = "zpk([], [30.51, -31.34, -184.38], -7817.5"
    with pytest.raises(FieldError) as info:
        session.evaluate({**REQUEST, "plant": {"expression": bad}})
    assert cli_error("analyze", "--plant", bad, "--loop", "1/(s+1)") == f"maglab: error: {info.value}"


def test_export_reloads_in_maglab_analyze(session):
    record = json.loads(session.export({**REQUEST, "format": "design_json"})["files"]["design.json"])
    ref = cli_json("analyze", "--plant", record["plant"]["expression"], "--controller",
                   record["controller"]["expression"], "--json")
    m = session.evaluate(REQUEST)["metrics"]
    assert ref["step"]["settling_time_s"] == pytest.approx(m["settling_time_s"], rel=1e-9)
    assert ref["controller"]["hinf"] == pytest.approx(m["hinf"], rel=1e-9)
    c = session.export({**REQUEST, "format": "c"})["files"]
    assert set(c) == {"maglab_controller.h", "maglab_controller.c"}
    assert "u(n)" in session.export({**REQUEST, "format": "equations"})["files"]["maglab_controller.txt"]
    section = session.export({**REQUEST, "format": "report_markdown"})["files"]["design.md"]
    assert f"| settling time | {m['settling_time_s'] * 1e3:.4g} ms |" in section
    assert record["controller"]["expression"] in section


def test_store_and_compare():
    session = DesignerSession(load_rig("mcgill-2015"))
    session.store({**REQUEST, "name": "a"})
    designs = session.store({**REQUEST, "params": {**TABLE41, "ks": 120}, "name": "b"})["designs"]
    assert [d["name"] for d in designs] == ["a", "b"]
    assert designs[0]["metrics"]["settling_time_s"] != designs[1]["metrics"]["settling_time_s"]
    assert designs[1]["record"]["parameters"]["ks"] == 120
    analysis = session.evaluate(REQUEST)["analysis"]
    loop = Loop(plant=as_system(THESIS_PLANT, "p").to_tf(),
                controller=as_system(designs[0]["record"]["controller"]["expression"], "c").to_tf())
    t, y = step_response(loop.T_zpk, analysis["step"]["horizon_s"], 400)
    assert designs[0]["step"]["t_s"].tolist() == t.tolist()
    assert np.max(np.abs(designs[0]["step"]["y"] - y)) < 1e-6
    with pytest.raises(FieldError) as info:
        session.store({**REQUEST, "step_m": "x"})
    assert info.value.field == "step_m" and len(session.stored()["designs"]) == 2


def test_other_families_evaluate(session):
    for family in session.describe()["families"]:
        params = {p["name"]: p["default"] for p in family["parameters"]}
        result = session.evaluate({"family": family["name"], "params": params})
        assert result["analysis"]["closed_loop_stable"]


@pytest.fixture()
def server():
    with designer_server() as srv:
        yield srv


def _request(server, method, path, body=None, headers=None):
    conn = http.client.HTTPConnection("127.0.0.1", server.server_port, timeout=60)
    conn.request(method, path, body=None if body is None else json.dumps(body), headers=headers or {})
    response = conn.getresponse()
    data = response.read()
    conn.close()
    return response.status, data


def test_token_and_host_are_checked(server):
    assert server.server_address[0] == "127.0.0.1"
    assert _request(server, "GET", "/")[0] == 403
    assert _request(server, "GET", "/?token=wrong")[0] == 403
    assert _request(server, "POST", "/api/evaluate", REQUEST, {"X-Maglab-Token": "wrong"})[0] == 403
    assert _request(server, "GET", f"/?token={server.token}", headers={"Host": "evil.example:80"})[0] == 403
    status, page = _request(server, "GET", f"/?token={server.token}")
    assert status == 200 and b'data-param="family"' in page
    status, body = _request(server, "POST", "/api/evaluate", {**REQUEST, "params": {**TABLE41, "ks": -1}},
                            {"X-Maglab-Token": server.token})
    assert status == 400 and json.loads(body)["field"] == "ks"


def test_cli_prints_the_url_first():
    proc = subprocess.Popen([sys.executable, "-m", "maglab", "designer", "--rig", "mcgill-2015"],
                            stdout=subprocess.PIPE, text=True)
    try:
        url = urllib.parse.urlsplit(proc.stdout.readline().strip())
        assert url.hostname == "127.0.0.1" and url.port and urllib.parse.parse_qs(url.query)["token"]
        conn = http.client.HTTPConnection("127.0.0.1", url.port, timeout=60)
        conn.request("GET", f"/api/session?{url.query}")
        assert json.loads(conn.getresponse().read())["rig"] == "mcgill-2015"
        conn.close()
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def test_cli_bad_rig_is_one_line():
    assert cli_error("designer", "--rig", "no-such-rig").startswith("maglab: error: ")


def _finished(session, job):
    deadline = time.monotonic() + 300
    while not job["done"] and time.monotonic() < deadline:
        time.sleep(0.2)
        job = session.tune_status({"job": job["id"]})
    assert job["done"] and job["error"] is None
    return job


def test_tune_is_auto_design_on_the_sampled_loop_from_the_current_point(session):
    job = _finished(session, session.tune({"family": "bmethod", "params": TABLE41}))
    rig = session.rig
    plant = linearize(rig, rig.z0_m).tf
    start, _ = start_point("bmethod", plant, TABLE41, rig.sample_period_s)
    assert job["start"] == pytest.approx(start, rel=1e-12)
    direct = auto_design("bmethod", plant, session.specs, seed=0, start=start).design.parameters
    params = job["result"]["params"]
    assert params["ks"] == pytest.approx(direct["ks"], rel=1e-12)
    assert params["omega2_rad_s"] == pytest.approx(direct["omega2_rad_s"], rel=1e-12)
    result = session.evaluate({"family": "bmethod", "params": params})
    assert result["sampled"]["stable"]
    assert all(check["pass"] for check in result["specs"]) == job["result"]["meets_specs"]
    with pytest.raises(FieldError) as info:
        session.tune({"family": "lqr", "params": {}})
    assert info.value.field == "family"


START_CASES = {"pd": {"gain": -30, "td_s": 0.03, "filter_time_s": 0.003},
               "pid": {"kp": -40, "ki": -100, "kd": -1.5, "filter_time_s": 0.001},
               "lead_lag": {"gain": -30, "zero1_rad_s": 100, "pole1_rad_s": 400, "zero2_rad_s": 30,
                            "pole2_rad_s": 1000},
               "bmethod": {**TABLE41, "lag_zero_rad_s": 5, "lag_pole_rad_s": 4, "lead_zero_rad_s": 100,
                           "lead_pole_rad_s": 300}}


@pytest.mark.parametrize("family", sorted(START_CASES))
def test_the_start_point_is_the_page_s_design_in_the_search_s_coordinates(family):
    """The search's own family, built at start_point's coordinates, is the page's controller (same C(jw))."""
    rig = load_rig("mcgill-2015")
    plant = linearize(rig, rig.z0_m).tf
    start, notes = start_point(family, plant, START_CASES[family], rig.sample_period_s)
    assert notes == []
    searched = AUTO_FAMILIES[AUTO_KINDS[family]](plant, plant_scales(plant, rig.sample_period_s))
    row = [start[n] for n in searched.names if n not in searched.integer] + [3] * len(searched.integer)
    w = np.array([1.0, 30.0, 300.0, 3000.0])
    tuned = as_zpk(searched.design(np.array(row)).controller).freqresp(w)
    page = as_zpk(build_design(family, plant, START_CASES[family], analyze=False).controller).freqresp(w)
    assert np.max(np.abs(tuned / page - 1)) < 1e-12


@pytest.mark.parametrize("family", ["pd", "lead_lag"])
def test_tune_every_family(session, family):
    job = _finished(session, session.tune({"family": family, "params": START_CASES[family]}))
    result = session.evaluate({"family": family, "params": job["result"]["params"]})
    assert all(check["pass"] for check in result["specs"]) == job["result"]["meets_specs"]


def test_lab_file_gives_rig_gap_and_specs(tmp_path):
    lab = tmp_path / "lab.toml"
    lab.write_text('rig = "mcgill-2015"\nz0_m = 0.005\n\n[specs]\nsettling_time_s = 0.2\novershoot_pct = 5.0\n',
                   encoding="utf-8")
    session = session_from_args(argparse.Namespace(lab=str(lab), rig=None, z0=None))
    assert session.z0_m == 0.005 and session.specs.overshoot_pct == 5.0
    checks = session.evaluate({"family": "bmethod", "params": TABLE41})["specs"]
    assert {c["name"]: c["limit"] for c in checks} == {"settling_time_s": 0.2, "overshoot_pct": 5.0}


def test_twin_is_the_report_s_scenario_on_the_rig(session):
    twin = session.twin({"family": "bmethod", "params": TABLE41, "duration_s": 0.4})
    rig = session.rig
    design = bmethod(linearize(rig, rig.z0_m).tf, 80, omega2_rad_s=490, k=3)
    direct = simulate(twin_scenario(rig, design, "step", 0.4)).metrics.to_dict()
    assert twin["metrics"]["settling_time_2pct_s"] == pytest.approx(direct["settling_time_2pct_s"], rel=1e-12)
    assert twin["metrics"]["overshoot_pct"] == pytest.approx(direct["overshoot_pct"], rel=1e-12)
    assert twin["series"]["gap_m"][0] == pytest.approx(rig.z0_m, rel=1e-6)
    assert len(twin["linear"]["gap_m"]) == len(twin["linear"]["time_s"]) == len(twin["linear"]["control_V"]) > 10
    with pytest.raises(FieldError) as info:
        session.twin(REQUEST)
    assert info.value.field == "plant"


def test_band_sets_the_continuous_settling_band_too(session):
    five = session.evaluate({**REQUEST, "band": 0.05})
    ref = cli_json("analyze", "--plant", THESIS_PLANT, "--loop", "80*(490/(s+490))^3/(s-30.51)", "--band", "0.05",
                   "--json")
    assert five["metrics"]["settling_time_s"] == pytest.approx(ref["step"]["settling_time_s"], rel=1e-6)
    assert five["analysis"]["step"]["settling_band"] == five["sampled"]["step"]["settling_band"] == 0.05


def test_specs_of_the_request_are_checked_and_validated_as_the_cli(session):
    result = session.evaluate({**REQUEST, "specs": {"overshoot_pct": 1.0, "cmax_db": 80.0, "ms_max_db": None}})
    checks = {c["name"]: c for c in result["specs"]}
    assert checks["overshoot_pct"]["limit"] == 1.0
    assert checks["overshoot_pct"]["pass"] == (checks["overshoot_pct"]["value"] <= 1.0)
    assert checks["cmax_db"]["value"] == pytest.approx(result["metrics"]["hinf_db"], rel=1e-12)
    assert checks["cmax_db"]["pass"] == (result["metrics"]["hinf_db"] <= 80.0)
    assert "ms_max_db" not in checks and result["spec_limits"]["ms_max_db"] is None
    with pytest.raises(FieldError) as info:
        session.evaluate({**REQUEST, "specs": {"overshoot_pct": -1}})
    assert info.value.field == "specs.overshoot_pct"
    cli = cli_error("design", "auto", "--kind", "bmethod", "--rig", "mcgill-2015", "--overshoot", "-1")
    assert cli == f"maglab: error: {info.value}"
    with pytest.raises(FieldError) as info:
        session.evaluate({**REQUEST, "specs": {"period_s": 1}})
    assert info.value.field == "specs"


def test_packed_arrays_are_the_plain_ones(server):
    plain = json.loads(_request(server, "POST", "/api/evaluate", REQUEST, {"X-Maglab-Token": server.token})[1])
    status, body = _request(server, "POST", "/api/evaluate", {**REQUEST, "arrays": "base64"},
                            {"X-Maglab-Token": server.token})
    packed = json.loads(body)
    assert status == 200
    for path in (("frequency", "w_rad_s"), ("frequency", "nyquist", "im"), ("frequency", "bode", "S", "mag_db"),
                 ("step", "y"), ("step", "sampled", "control_V")):
        a, b = plain, packed
        for key in path:
            a, b = a[key], b[key]
        decoded = np.frombuffer(base64.b64decode(b["f64"]), dtype="<f8")
        assert decoded.tolist() == a
    assert packed["metrics"] == plain["metrics"]


def test_a_marker_change_reuses_the_analysis():
    session = DesignerSession(load_rig("mcgill-2015"))
    first = session._evaluate(REQUEST)
    assert session._evaluate({**REQUEST, "marker_w_rad_s": 99.0, "step_m": 2e-3}).design is first.design
    assert session._evaluate({**REQUEST, "params": {**TABLE41, "ks": 81}}).design is not first.design


TUNED = {"ks": 61.02184628778678, "omega2_rad_s": 861.8230837612901, "k": 3, "lag_zero_rad_s": 30.359682061284477,
         "lag_pole_rad_s": 30.165183236410734, "lead_zero_rad_s": 220.75804978362325,
         "lead_pole_rad_s": 251.10784498038097}   # an earlier tune's Method B, meeting the default specs


def test_the_search_keeps_a_good_start():
    """One generation from a start that meets the specs returns it; the same search without the start does not
    meet them."""
    rig = load_rig("mcgill-2015")
    plant = linearize(rig, rig.z0_m).tf
    specs = DesignerSession(rig).specs
    start, _ = start_point("bmethod", plant, TUNED, specs.period_s)
    kept = auto_design("bmethod", plant, specs, seed=3, generations=1, start=start)
    assert kept.meets and kept.design.parameters["ks"] == pytest.approx(TUNED["ks"], rel=1e-9)
    assert not auto_design("bmethod", plant, specs, seed=3, generations=1).meets
    with pytest.raises(DesignError, match="start.omega2_rad_s"):
        auto_design("bmethod", plant, specs, generations=1, start={**start, "omega2_rad_s": -1.0})
