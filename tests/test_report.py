"""``maglab report`` on the default rig: the HTML parses, every figure is there, the numbers are those of the
separate commands (``maglab analyze`` / ``maglab simulate`` on the same designs), the sampled loops' verdicts are
shown, the outputs are written whole or not at all."""

import base64
import contextlib
import io
import json
from html.parser import HTMLParser
from pathlib import Path

import pytest

from maglab.cli.main import main
from maglab.cli.report_cmd import write_files
from maglab.lab import default_lab, load_lab
from maglab.report.pipeline import POOR_MS_DB, POOR_PM_DEG, run_report


class _Collector(HTMLParser):
    def __init__(self):
        super().__init__()
        self.images, self.tables, self.text, self.external, self.warnings = [], 0, [], [], []
        self._in_warning = False

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        self._in_warning = attrs.get("class") == "warn"
        if tag == "img":
            self.images.append(attrs.get("src", ""))
        if tag == "table":
            self.tables += 1
        for key in ("src", "href"):
            if attrs.get(key, "").startswith(("http:", "https:", "//")):
                self.external.append(attrs[key])

    def handle_data(self, data):
        self.text.append(data)
        if self._in_warning:
            self.warnings.append(data)

    def handle_endtag(self, tag):
        self._in_warning = False


def _parse(html):
    parser = _Collector()
    parser.feed(html)
    parser.close()
    return parser


@pytest.fixture(scope="module")
def report_run(tmp_path_factory):
    """The default job: (output folder, the summary `maglab report --json` printed)."""
    out = tmp_path_factory.mktemp("report") / "out"
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        assert main(["report", "--out", str(out), "--json"]) == 0
    return out, json.loads(stdout.getvalue())


@pytest.fixture(scope="module")
def report_dir(report_run):
    return report_run[0]


def _same(a, b, path=""):
    """Recursive equality, floats to rel 1e-6 (the controller goes through its printed expression)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), (path, sorted(a), sorted(b))
        for key in a:
            _same(a[key], b[key], f"{path}.{key}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), path
        for k, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{path}[{k}]")
    elif isinstance(a, float) and not isinstance(b, bool):
        assert b == pytest.approx(a, rel=1e-6, abs=1e-9), path
    else:
        assert a == b, path


def test_report_html_is_self_contained_with_every_figure(report_dir):
    html = (report_dir / "report.html").read_text(encoding="utf-8")
    parser = _parse(html)
    figures = sorted(p.stem for p in (report_dir / "figures").glob("*.png"))
    assert figures == ["bode_controllers", "bound", "nyquist", "step_linear", "tracking", "twin_disturbance",
                       "twin_step"]
    assert len(parser.images) == len(figures)
    for src in parser.images:
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    assert parser.external == [] and parser.tables >= 8
    data = json.loads((report_dir / "report.json").read_text())
    text = " ".join(parser.text)
    for name, design in data["designs"].items():
        assert name in text
        settling_ms = design["analysis"]["step"]["settling_time_s"] * 1e3
        assert f"{settling_ms:.4g} ms" in text
    assert (report_dir / "summary.md").read_text().startswith("# maglab report: mcgill-2015")
    # no lab file: no measurements, and the page says so instead of identifying someone else's rig
    assert data["identification"] == {"measurements": [], "changes": []}
    assert "No measurements in the lab file" in text and "mudry_force_field" not in html
    assert "100 (y_peak - y_final)/|y_final|" in text


def test_report_analysis_is_maglab_analyze_json(report_dir, capsys):
    """report.json's analysis of each design is, key for key, what `maglab analyze --json` prints for its controller."""
    data = json.loads((report_dir / "report.json").read_text())
    for name, design in data["designs"].items():
        argv = ["analyze", "--rig", "mcgill-2015", "--z0", "0.006", f"--controller={design['controller']}", "--json"]
        if design["prefilter"] is not None:
            argv.insert(-1, f"--prefilter={design['prefilter']}")
        capsys.readouterr()
        assert main(argv) == 0, name
        _same(json.loads(capsys.readouterr().out), design["analysis"], name)


def test_report_shows_each_sampled_verdict_and_warns_when_poor(report_run):
    out, summary = report_run
    data = json.loads((out / "report.json").read_text())
    parser = _parse((out / "report.html").read_text(encoding="utf-8"))
    warnings = " ".join(parser.warnings)
    assert set(summary["designs"]) == set(data["designs"]) and summary["rig"] == "mcgill-2015"
    for name, sampled in data["discretization"].items():
        pm, ms = sampled["phase_margin_deg"], sampled["Ms_db"]
        poor = (not sampled["stable"]) or pm is None or pm < POOR_PM_DEG or ms is None or ms > POOR_MS_DB
        verdict = data["designs"][name]["sampled_verdict"]
        assert verdict["poor"] == poor == summary["designs"][name]["sampled"]["poor"], name
        if poor:
            assert name in warnings and "POOR" in warnings
    assert sorted(summary["files"]) == sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())
    assert "verdict" in (out / "designs.txt").read_text()


def test_report_writes_the_lab_it_ran_and_it_reloads(report_dir):
    lab = load_lab(report_dir / "lab.toml")
    assert lab.to_dict() == default_lab().to_dict() | {"description": lab.description}
    rig_toml = (report_dir / "rig.toml").read_text()
    assert 'name = "mcgill-2015"' in rig_toml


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


def test_report_keeps_the_bound_and_each_design_as_a_ratio_to_it(report_dir):
    """report.json's bound is `maglab bound` on the rig at its period for the lab's step; no design beats it, and
    each design's ratio is its twin settling over the bound (also printed on the page)."""
    data = json.loads((report_dir / "report.json").read_text())
    bound = data["bound"]
    assert bound["period_s"] == data["settings"]["sample_period_s"] and bound["step_m"] == data["settings"]["step_m"]
    assert bound["band"] == data["settings"]["settling_band"] and bound["solver_status"] == "Solve_Succeeded"
    minimum = bound["minimum_time_s"]
    assert 0.0 < minimum < 0.1
    text = " ".join(_parse((report_dir / "report.html").read_text(encoding="utf-8")).text)
    assert f"{minimum * 1e3:.4g} ms" in text
    for name, step in data["twin_step"].items():
        assert step["settling_time_s"] > minimum, name
        ratio = bound["ratio_to_bound"][name]
        assert ratio == pytest.approx(step["settling_time_s"] / minimum, rel=1e-12)
        assert f"{ratio:.3g} x" in text
def test_report_robustness_is_maglab_robust_on_the_same_scenario(report_dir, capsys):
    """report.json's robust.<design>: the Monte Carlo of the design's step scenario on the rig file's uncertainty,
    as `maglab robust SCENARIO` computes it with the same seed and counts; the section is on the page."""
    data = json.loads((report_dir / "report.json").read_text())
    assert set(data["robust"]) == set(data["designs"])
    by_slug = {"-".join("".join(c if c.isalnum() else " " for c in n.lower()).split()): n for n in data["designs"]}
    checked = 0
    for path in sorted((report_dir / "scenarios").glob("*-step.toml")):
        name = by_slug[path.stem[: -len("-step")]]
        mine = data["robust"][name]
        assert mine["reason"] is None and mine["runs"] == 200 and mine["linear"]["runs"] == 8
        if name not in ("PD", "Method B (thesis J21, reference)"):
            continue
        capsys.readouterr()
        assert main(["robust", "--scenario", str(path), "--samples", "200", "--seed", str(data["settings"]["seed"]),
                     "--linear-samples", "8", "--json"]) == 0
        robust = json.loads(capsys.readouterr().out)
        assert robust["hold_fraction"] == mine["hold_fraction"], name
        _same(robust["settling_time_s"], mine["settling_time_s"], name)
        _same(robust["linear"]["phase_margin_deg"], mine["linear"]["phase_margin_deg"], name)
        checked += 1
    assert checked == 2
    reference = data["robust"]["Method B (thesis J21, reference)"]
    assert reference["hold_fraction"] < data["robust"]["PD"]["hold_fraction"]   # PM < 0 at 10 ms (thesis J21)
    html = (report_dir / "report.html").read_text()
    assert "Robustness over the rig&#x27;s uncertainty" in html or "Robustness over the rig's uncertainty" in html


def test_report_tracks_the_planned_move_with_every_design_within_1_5x_of_the_bound(report_dir):
    """report.json's tracking: every design's loop with the planned move fed forward (maglab.judge.trajectory_step
    on the same plan), each slower than the bound and, on the McGill twin at 10 ms, within 1.5x of it."""
    data = json.loads((report_dir / "report.json").read_text())
    tracking, minimum = data["tracking"], data["bound"]["minimum_time_s"]
    assert tracking["reason"] is None and set(tracking["designs"]) == set(data["designs"])
    assert minimum < tracking["move_time_s"] < 1.5 * minimum   # the plan keeps 20 % of the range for the loop
    for name, entry in tracking["designs"].items():
        assert entry["levitated"] and entry["reason"] is None, name
        assert minimum < entry["settling_time_s"] <= 1.5 * minimum, name
        assert entry["ratio_to_bound"] == pytest.approx(entry["settling_time_s"] / minimum, rel=1e-12)
        assert entry["overshoot_pct"] <= 2.0 and entry["peak_coil_voltage_V"] <= 24.0 + 1e-9, name
    text = " ".join(_parse((report_dir / "report.html").read_text(encoding="utf-8")).text)
    assert "Two degrees of freedom: the planned move fed forward" in text


def test_report_runs_on_a_current_driven_rig_without_sensor_calibration():
    """heig-vd-2008: current driver, no [sensor] table (the twin then uses an ideal laser)."""
    messages = []
    result = run_report(default_lab("heig-vd-2008"), progress=messages.append)
    assert result.data["rig"]["driver"]["mode"] == "current"
    assert set(result.data["twin"]) == set(result.data["designs"])
    for name, runs in result.data["twin"].items():
        assert runs["step"]["levitated"] and runs["disturbance"]["levitated"], name
        assert runs["step"]["peak_coil_voltage_V"] is None      # a current driver: no coil voltage is modelled
    assert any("twin" in m for m in messages) and messages[0] == "rig: heig-vd-2008"


def test_report_refuses_an_out_that_is_a_file_before_computing(tmp_path, capsys):
    target = tmp_path / "report.html"
    target.write_text("mine")
    status = main(["report", "--out", str(target)])
    captured = capsys.readouterr()
    assert status == 2 and captured.out == ""
    assert captured.err == f"maglab: error: The --out folder '{target}' exists and is not a folder.\n"
    assert target.read_text() == "mine" and sorted(p.name for p in tmp_path.iterdir()) == ["report.html"]


@pytest.mark.parametrize("existing", [False, True])
def test_report_files_are_written_whole_or_not_at_all(tmp_path, monkeypatch, existing):
    """An interruption (Ctrl-C) in the middle of writing leaves no output file and no staging folder behind."""
    out = tmp_path / "out"
    if existing:
        out.mkdir()
        (out / "report.html").write_text("old report")
    files = {"report.html": b"new", "report.json": b"{}", "figures/a.png": b"png", "figures/b.png": b"png"}
    real_write = Path.write_bytes
    calls = []

    def interrupted(self, data):
        calls.append(self.name)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real_write(self, data)

    monkeypatch.setattr(Path, "write_bytes", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_files(files, out)
    monkeypatch.undo()
    if existing:
        assert sorted(p.name for p in out.rglob("*")) == ["report.html"]
        assert (out / "report.html").read_text() == "old report"
    else:
        assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == (["out"] if existing else [])
    written = write_files(files, out)
    assert sorted(str(p.relative_to(out)) for p in written) == sorted(files)
    assert (out / "report.html").read_bytes() == b"new" and (out / "figures" / "b.png").read_bytes() == b"png"
