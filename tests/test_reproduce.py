"""``maglab reproduce``: every reference number of the sources is reproduced within its tolerance."""

import json

import pytest

from maglab.cli import reproduce_cmd
from maglab.cli.main import main
from maglab.report.reproduce import ReproductionRow, reproduction_rows


def test_every_source_row_is_within_tolerance():
    rows = reproduction_rows()
    failing = [(r.source, r.quantity, r.source_value, r.maglab_value) for r in rows if not r.within_tolerance]
    assert failing == []
    sources = {r.source for r in rows}
    assert {"H (3.61)", "H (3.62)", "M 3.3", "M 4.6", "Table 4.1 col 3", "Table 4.3 col 2",
            "Table 4.4 col 3 (J22)"} <= sources


def test_cli_prints_json_table(capsys):
    assert main(["reproduce", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["rows_total"] == result["within_tolerance"] == len(result["rows"]) > 60


def test_cli_exits_non_zero_when_a_row_is_out_of_tolerance(monkeypatch, capsys):
    bad = ReproductionRow("test", "a number", "", 1.0, 1.5, 0.01)
    monkeypatch.setattr(reproduce_cmd, "reproduction_rows", lambda: [bad])
    assert main(["reproduce"]) == 1
    assert "NO" in capsys.readouterr().out


@pytest.mark.parametrize("value,ok", [(50.0, True), (52.0, True), (49.0, False)])
def test_at_least_rows(value, ok):
    assert ReproductionRow("M 5", "static error", "%", 50.0, value, 0.0, relative=False,
                           at_least=True).within_tolerance is ok
