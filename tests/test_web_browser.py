"""End-to-end tests of the designer in a real headless browser (Debian's chromium driven by Playwright).

Skipped only when /usr/bin/chromium is absent (.ci/run installs it). Playwright's own browsers are never used.
"""

import contextlib
import io
import json
import os

import pytest
from playwright.sync_api import sync_playwright

from maglab.cli.main import main
from maglab.design.thesis import thesis_table41_design
from maglab.lti import as_system
from tests.conftest import designer_server

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]
THESIS_PLANT = "zpk([], [30.51, -31.34, -184.38], -7817.5)"

pytestmark = pytest.mark.skipif(not os.path.exists(CHROMIUM), reason=f"chromium is not installed at {CHROMIUM} "
                                "(.ci/run installs it: apt-get install -y chromium)")


def cli(*argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main(list(argv))
    return status, out.getvalue(), err.getvalue().strip()


@pytest.fixture(scope="module")
def server():
    with designer_server() as srv:
        yield srv


@pytest.fixture(scope="module")
def browser():
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield b
        b.close()


def settle(page, before):
    """Wait until the page finished an update started after ``before`` updates, with nothing pending."""
    page.wait_for_function("n => { const s = window.maglabDesigner; return s.updates > n && !s.inFlight && !s.dirty; }",
                           arg=before, timeout=60000)


def updates(page):
    return page.evaluate("window.maglabDesigner.updates")


def metric(page, name):
    return float(page.locator(f"[data-metric={name}]").first.get_attribute("data-value"))


def set_number(page, name, value):
    before = updates(page)
    page.fill(f"input[type=number][data-param={name}]", str(value))
    settle(page, before)


@pytest.fixture()
def page(server, browser):
    pg = browser.new_page(viewport={"width": 1500, "height": 1300})
    errors = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.goto(server.url)
    settle(pg, 0)
    before = updates(pg)
    pg.check("input[data-param=plant_kind][value=expression]")
    pg.fill("input[data-param=plant_expression]", THESIS_PLANT)
    pg.dispatch_event("input[data-param=plant_expression]", "change")
    settle(pg, before)
    yield pg
    assert errors == []
    pg.close()


def test_table41_read_back_matches_maglab_analyze(page, tmp_path):
    slider = page.locator("input[type=range][data-param=ks]")
    before = updates(page)
    slider.focus()
    for _ in range(5):
        page.keyboard.press("ArrowRight")   # move the Ks slider: Ks changes, the page updates
    settle(page, before)
    moved = float(page.input_value("input[type=number][data-param=ks]"))
    assert moved > 80 and metric(page, "settling_time_s") > 0
    for name, value in (("ks", 80), ("omega2_rad_s", 490), ("k", 3)):
        set_number(page, name, value)
    status, out, _ = cli("analyze", "--plant", THESIS_PLANT, "--loop", "80*(490/(s+490))^3/(s-30.51)", "--json")
    ref = json.loads(out)
    assert status == 0
    assert metric(page, "settling_time_s") == pytest.approx(ref["step"]["settling_time_s"], rel=1e-6)
    assert metric(page, "overshoot_pct") == pytest.approx(ref["step"]["overshoot_pct"], rel=1e-6)
    assert metric(page, "phase_margin_deg") == pytest.approx(ref["margins"]["phase_margin_deg"], rel=1e-6)
    assert metric(page, "hinf") == pytest.approx(ref["controller"]["hinf"], rel=1e-6)
    ranges = json.loads(page.locator(".ks-range").get_attribute("data-ks-range"))
    assert ranges[0][0] == pytest.approx(30.51, rel=1e-6) and 80 < ranges[0][1] < 1000
    shot = tmp_path / "designer.png"
    page.screenshot(path=str(shot), full_page=True)
    assert shot.stat().st_size > 10000


def _direct_s_t(w):
    plant = as_system(THESIS_PLANT, "plant").to_tf()
    c = thesis_table41_design(80, 490, 3, plant=plant, analyze=False).controller.to_tf()
    j = complex(c(1j * w) * plant(1j * w))
    return abs(1 / (1 + j)), abs(j / (1 + j))


def test_frequency_marker_reads_s_and_t(page):
    set_number(page, "marker_w_rad_s", 150)
    s_abs, t_abs = _direct_s_t(150.0)
    assert metric(page, "S_abs") == pytest.approx(s_abs, rel=1e-9)
    assert metric(page, "T_abs") == pytest.approx(t_abs, rel=1e-9)
    box = page.locator("#nyquist").bounding_box()
    before = updates(page)
    page.mouse.move(box["x"] + 0.35 * box["width"], box["y"] + 0.75 * box["height"])
    page.mouse.down()
    page.mouse.move(box["x"] + 0.30 * box["width"], box["y"] + 0.70 * box["height"], steps=4)
    page.mouse.up()
    settle(page, before)
    w = metric(page, "marker_w_rad_s")
    assert w != 150
    s_abs, t_abs = _direct_s_t(w)
    assert metric(page, "S_abs") == pytest.approx(s_abs, rel=1e-9)
    assert metric(page, "T_abs") == pytest.approx(t_abs, rel=1e-9)


def test_store_two_designs_and_compare(page):
    page.fill("input[data-param=name]", "Ks 80")
    page.click("#store")
    page.wait_for_selector("#compare [data-design-index='0'][data-metric=settling_time_s]")
    first = metric(page, "settling_time_s")
    set_number(page, "ks", 150)
    second = metric(page, "settling_time_s")
    page.fill("input[data-param=name]", "Ks 150")
    page.click("#store")
    page.wait_for_selector("#compare [data-design-index='1'][data-metric=settling_time_s]")
    names = page.locator("#compare tr").first.locator("td[data-design-index]").all_text_contents()
    assert names[-2:] == ["Ks 80", "Ks 150"]
    cells = page.locator("#compare [data-metric=settling_time_s]")
    n = cells.count()
    assert float(cells.nth(n - 2).get_attribute("data-value")) == pytest.approx(first, rel=1e-12)
    assert float(cells.nth(n - 1).get_attribute("data-value")) == pytest.approx(second, rel=1e-12)
    assert first != second
    drawn = page.evaluate("window.maglabDesigner.stored.slice(-2).map(d => [d.name, d.step.y.length])")
    assert drawn == [["Ks 80", 400], ["Ks 150", 400]]   # their steps are drawn beside the current one


def test_export_reloads_with_maglab_analyze(page):
    page.select_option("select[data-param=format]", "design_json")
    page.click("#export")
    text = page.locator("pre[data-export-file='design.json']").text_content()
    record = json.loads(text)
    status, out, _ = cli("analyze", "--plant", record["plant"]["expression"], "--controller",
                         record["controller"]["expression"], "--json")
    assert status == 0
    ref = json.loads(out)
    assert ref["step"]["settling_time_s"] == pytest.approx(metric(page, "settling_time_s"), rel=1e-9)
    assert ref["margins"]["phase_margin_deg"] == pytest.approx(metric(page, "phase_margin_deg"), rel=1e-9)


def test_bad_expression_shows_its_error_and_the_page_keeps_working(page):
    bad = "zpk([], [30.51, -31.34, -184.38], -7817.5"
    before = updates(page)
    page.fill("input[data-param=plant_expression]", bad)
    page.dispatch_event("input[data-param=plant_expression]", "change")
    settle(page, before)
    shown = page.locator("[data-error-for=plant_expression]").text_content()
    status, _, err = cli("analyze", "--plant", bad, "--loop", "1/(s+1)")
    assert status == 2 and err == f"maglab: error: {shown}"
    before = updates(page)
    page.fill("input[data-param=plant_expression]", THESIS_PLANT)
    page.dispatch_event("input[data-param=plant_expression]", "change")
    settle(page, before)
    assert page.locator("[data-error-for=plant_expression]").text_content() == ""
    set_number(page, "ks", 100)
    assert metric(page, "settling_time_s") > 0 and page.locator("#status").text_content() == "up to date"


@pytest.mark.parametrize("family, moved", [("bmethod", "ks"), ("lead_lag", "gain")])
def test_tune_loads_its_design_from_the_current_point(page, family, moved):
    page.check("input[data-param=plant_kind][value=rig]")
    before = updates(page)
    page.dispatch_event("input[data-param=plant_kind][value=rig]", "change")
    settle(page, before)
    if family != "bmethod":
        before = updates(page)
        page.select_option("select[data-param=family]", family)
        settle(page, before)
    start = float(page.input_value(f"input[type=number][data-param={moved}]"))
    messages = []
    page.on("response", lambda r: messages.append(r.json()["message"]) if r.url.endswith("/api/tune/status") else None)
    before = updates(page)
    page.click("#tune")
    page.wait_for_function("() => ['done', 'error'].includes(document.querySelector('#tune-progress').dataset.tune)",
                           timeout=300000)
    assert page.locator("#tune-progress").get_attribute("data-tune") == "done"
    settle(page, before)
    text = page.locator("#tune-progress").text_content()
    passes = page.locator("[data-spec-check]").evaluate_all(
        "cells => cells.filter(c => c.dataset.pass !== '').map(c => c.dataset.pass)")
    assert passes and (all(p == "true" for p in passes) == text.startswith("meets the specs"))
    assert float(page.input_value(f"input[type=number][data-param={moved}]")) != start
    assert messages   # the progress was polled and shown


def test_specs_are_edited_with_pass_fail_colours_and_the_cli_s_messages(page):
    overshoot = float(page.locator("[data-spec-check=overshoot_pct]").get_attribute("data-value"))
    assert overshoot == pytest.approx(metric(page, "sampled_overshoot_pct"), rel=1e-12)
    for limit, verdict, color in ((2 * overshoot, "true", "#2a2"), (overshoot / 2, "false", "#d22")):
        before = updates(page)
        page.fill("input[data-spec=overshoot_pct]", str(limit))
        settle(page, before)
        cell = page.locator("[data-spec-check=overshoot_pct]")
        assert cell.get_attribute("data-pass") == verdict
        assert cell.get_attribute("class") == ("pass" if verdict == "true" else "fail")
        assert page.evaluate("specColor('overshoot_pct', window.maglabDesigner.last)") == color
    before = updates(page)
    page.uncheck("input[data-enable-spec=overshoot_pct]")
    settle(page, before)
    assert page.locator("[data-spec-check=overshoot_pct]").get_attribute("data-pass") == ""
    before = updates(page)
    page.check("input[data-enable-spec=cmax_db]")
    page.fill("input[data-spec=cmax_db]", "-5")   # any dB value is a valid limit: it fails
    settle(page, before)
    assert page.locator("[data-spec-check=cmax_db]").get_attribute("data-pass") == "false"
    before = updates(page)
    page.fill("input[data-spec=settling_time_s]", "-1")
    settle(page, before)
    shown = page.locator("[data-error-for='specs.settling_time_s']").text_content()
    status, _, err = cli("design", "auto", "--kind", "bmethod", "--rig", "mcgill-2015", "--settling-time", "-1")
    assert status == 2 and err == f"maglab: error: {shown}"
    assert "invalid" in page.locator("input[data-spec=settling_time_s]").get_attribute("class")
    set_number(page, "ks", 90)   # the page keeps working: the bad limit still holds the update back
    assert page.locator("[data-error-for='specs.settling_time_s']").text_content() == shown
    before = updates(page)
    page.fill("input[data-spec=settling_time_s]", "0.3")
    settle(page, before)
    assert page.locator("[data-error-for='specs.settling_time_s']").text_content() == ""
    assert page.locator("[data-spec-check=settling_time_s]").get_attribute("data-pass") in ("true", "false")


def test_run_on_the_twin_shows_its_metrics(page, server):
    page.check("input[data-param=plant_kind][value=rig]")
    before = updates(page)
    page.dispatch_event("input[data-param=plant_kind][value=rig]", "change")
    settle(page, before)
    for name, value in (("ks", 80), ("omega2_rad_s", 490), ("k", 3)):
        set_number(page, name, value)
    page.click("#twin")
    page.wait_for_selector("[data-metric=twin_overshoot_pct]", timeout=300000)
    direct = server.session.twin({"family": "bmethod", "params": {"ks": 80, "omega2_rad_s": 490, "k": 3}})["metrics"]
    assert metric(page, "twin_overshoot_pct") == pytest.approx(direct["overshoot_pct"], rel=1e-12)
    assert metric(page, "twin_settling_time_2pct_s") == pytest.approx(direct["settling_time_2pct_s"], rel=1e-12)


def test_a_burst_of_changes_is_coalesced_into_one_more_request(page, server):
    """20 slider moves in one task: the first is sent, the 19 others merge into one request with the last value."""
    sent = []
    page.on("request", lambda r: sent.append(json.loads(r.post_data)) if r.url.endswith("/api/evaluate") else None)
    before = updates(page)
    page.evaluate("positions => { const el = document.querySelector('input[type=range][data-param=ks]'); "
                  "for (const p of positions) { el.value = p; el.dispatchEvent(new Event('input')); } }",
                  list(range(480, 560, 4)))
    settle(page, before)
    assert updates(page) - before == 2 and len(sent) == 2
    last = float(page.input_value("input[type=number][data-param=ks]"))
    assert sent[-1]["params"]["ks"] == last != sent[0]["params"]["ks"]
    direct = server.session.evaluate({**sent[-1], "arrays": None})["metrics"]
    assert metric(page, "settling_time_s") == pytest.approx(direct["settling_time_s"], rel=1e-12)
