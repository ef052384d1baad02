"""``maglab report`` on the default rig: the HTML parses, every figure is there, the numbers are those of the
separate commands (``maglab analyze`` / ``maglab simulate`` on the same designs)."""

import base64
import json
from html.parser import HTMLParser

import pytest

from maglab.cli.main import main


class _Collector(HTMLParser):
    def __init__(self):
        super().__init__()
        self.images, self.tables, self.text, self.external = [], 0, [], []

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "img":
            self.images.append(attrs.get("src", ""))
        if tag == "table":
            self.tables += 1
        for key in ("src", "href"):
            if attrs.get(key, "").startswith(("http:", "https:", "//")):
                self.external.append(attrs[key])

    def handle_data(self, data):
        self.text.append(data)


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    assert main(["report", "--out", str(out)]) == 0
    return out


def test_report_html_is_self_contained_with_every_figure(report_dir):
    html = (report_dir / "report.html").read_text(encoding="utf-8")
    parser = _Collector()
    parser.feed(html)
    parser.close()
    figures = sorted(p.stem for p in (report_dir / "figures").glob("*.png"))
    assert len(figures) == 6 and len(parser.images) == len(figures)
    for src in parser.images:
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    assert parser.external == [] and parser.tables >= 8
    data = json.loads((report_dir / "report.json").read_text())
    text = " ".join(parser.text)
    for name, design in data["designs"].items():
        assert name in text
        settling_ms = design["analysis"]["settling_time_s"] * 1e3
        assert f"{settling_ms:.4g} ms" in text
    assert (report_dir / "summary.md").read_text().startswith("# maglab report: mcgill-2015")


def test_report_numbers_equal_maglab_analyze(report_dir, capsys):
    data = json.loads((report_dir / "report.json").read_text())
    for name, design in data["designs"].items():
        argv = ["analyze", "--rig", "mcgill-2015", "--z0", "0.006", f"--controller={design['controller']}", "--json"]
        if design["prefilter"] is not None:
            argv.insert(-1, f"--prefilter={design['prefilter']}")
        capsys.readouterr()
        assert main(argv) == 0, name
        analyzed = json.loads(capsys.readouterr().out)
        mine = design["analysis"]
        assert analyzed["closed_loop_stable"] == mine["closed_loop_stable"]
        assert analyzed["step"]["settling_time_s"] == pytest.approx(mine["settling_time_s"], rel=1e-6)
        assert analyzed["step"]["overshoot_pct"] == pytest.approx(mine["overshoot_pct"], rel=1e-6, abs=1e-9)
        assert analyzed["margins"]["Ms_db"] == pytest.approx(mine["Ms_db"], rel=1e-6)
        if mine["Cmax_db"] is None:      # infinite (an integrator): null in JSON from both
            assert analyzed["controller"]["hinf_db"] is None
        else:
            assert analyzed["controller"]["hinf_db"] == pytest.approx(mine["Cmax_db"], rel=1e-6)


def test_report_numbers_equal_maglab_simulate(report_dir, capsys):
    data = json.loads((report_dir / "report.json").read_text())
    scenarios = sorted((report_dir / "scenarios").glob("*-step.toml"))
    assert len(scenarios) == len(data["designs"])
    by_slug = {"-".join("".join(c if c.isalnum() else " " for c in n.lower()).split()): n for n in data["designs"]}
    for path in scenarios:
        name = by_slug[path.stem[: -len("-step")]]
        capsys.readouterr()
        assert main(["simulate", str(path), "--json"]) == 0
        simulated = json.loads(capsys.readouterr().out)["metrics"]
        mine = data["twin"][name]["step"]
        for key in ("settling_time_2pct_s", "overshoot_pct", "static_error_m", "peak_coil_voltage_V"):
            assert simulated[key] == pytest.approx(mine[key], rel=1e-9, abs=1e-12), (name, key)


def test_report_runs_on_a_current_driven_rig_without_sensor_calibration():
    """heig-vd-2008: current driver, no [sensor] table (the twin then uses an ideal laser)."""
    from maglab.report.pipeline import run_report

    messages = []
    result = run_report("heig-vd-2008", progress=messages.append)
    assert result.data["rig"]["driver"]["mode"] == "current"
    assert set(result.data["twin"]) == set(result.data["designs"])
    for name, runs in result.data["twin"].items():
        assert runs["step"]["levitated"] and runs["disturbance"]["levitated"], name
        assert runs["step"]["peak_coil_voltage_V"] is None      # a current driver: no coil voltage is modelled
    assert any("twin" in m for m in messages) and messages[0] == "rig: heig-vd-2008"
