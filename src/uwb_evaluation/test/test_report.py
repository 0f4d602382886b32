"""The report of real, judged UTIL flights: page, figures and JSON agree, and it is written whole or not at all."""

from __future__ import annotations

import dataclasses
import json
from html.parser import HTMLParser

import pytest

from uwb_common.core.errors import ConfigurationError
from uwb_evaluation.core import report as report_module
from uwb_evaluation.core.judgement import group_summary
from uwb_evaluation.core.report import write_report

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


class ReportPage(HTMLParser):
    """The page's image sources, its table cells by row (data-run / data-layout) and key, and its group summaries."""

    def __init__(self, text: str):
        super().__init__()
        self.images: list[str] = []
        self.cells: dict[str, dict[str, str]] = {}
        self.group_figures: dict[str, dict[str, str]] = {}
        self._row = self._key = self._group = None
        self.feed(text)

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "img":
            self.images.append(attrs["src"])
        if tag == "tr" and ("data-run" in attrs or "data-layout" in attrs):
            self._row = attrs.get("data-run", attrs.get("data-layout"))
            self.cells.setdefault(self._row, {})
        if tag == "p" and "data-group" in attrs:
            self._group = attrs["data-group"]
            self.group_figures[self._group] = {}
        if "data-key" in attrs:
            self._key = attrs["data-key"]

    def handle_endtag(self, tag):
        if tag == "tr":
            self._row = None
        if tag == "p":
            self._group = None

    def handle_data(self, data):
        if self._key is None:
            return
        if self._row is not None:
            self.cells[self._row][self._key] = data
        elif self._group is not None:
            self.group_figures[self._group][self._key] = data
        self._key = None


def read_report(index):
    return ReportPage(index.read_text()), json.loads((index.parent / "report.json").read_text())


def assert_cell_shows(cell: str, value) -> None:
    """`cell` is `value` rounded to the decimals it shows (a share in per cent)."""
    if value is None:
        assert cell == "–"
        return
    number = cell.removesuffix("%")
    decimals = len(number.partition(".")[2])
    scale = 100 if cell.endswith("%") else 1
    assert float(number) == pytest.approx(scale * value, abs=0.51 * 10 ** -decimals)


def test_every_figure_the_page_names_is_a_png_in_the_report(util_report):
    page, report = read_report(util_report)
    figures_dir = util_report.parent / "figures"
    # Two runs (path/error/residuals each), two groups' bar charts, one layout heatmap: nothing more, nothing less.
    assert len(page.images) == 5
    assert sorted(page.images) == sorted(f"figures/{path.name}" for path in figures_dir.iterdir())
    for source in page.images:
        assert not source.startswith(("/", "http")), "the page must stand alone in its folder"
        assert (util_report.parent / source).read_bytes()[:8] == PNG_MAGIC
    named = [run["figure"] for run in report["runs"]] + [group["figure"] for group in report["groups"].values()]
    assert sorted(named + [layout["figure"] for layout in report["layouts"]]) == sorted(page.images)


def test_the_json_holds_every_runs_summary_and_the_group_summary(util_report, util_judgements):
    _, report = read_report(util_report)
    for run, judgement in zip(report["runs"], util_judgements, strict=True):
        expected = json.loads(json.dumps(judgement.summary()))
        assert {key: run[key] for key in expected} == expected
    expected_groups = group_summary(util_judgements)
    assert {group: {key: entry[key] for key in expected_groups[group]} for group, entry in report["groups"].items()} \
        == expected_groups
    assert report["notes"] == {"data": "UTIL 0426 flights replayed offline through the ESKF"}


def test_the_tables_show_the_numbers_of_the_json(util_report):
    page, report = read_report(util_report)
    for run in report["runs"]:
        cells = page.cells[run["name"]]
        assert len(cells) == 14
        for key, cell in cells.items():
            if key == "recoveries":
                assert int(cell) == len(run["recoveries"])
            else:
                assert_cell_shows(cell, run[key])
    for group, entry in report["groups"].items():
        for key, cell in page.group_figures[group].items():
            assert_cell_shows(cell, entry[key])
    layout = report["layouts"][0]
    cells = page.cells[layout["name"]]
    assert_cell_shows(cells["heatmap_mean_rmse_m"], layout["heatmap"]["mean_rmse_m"])
    assert int(cells["pairs"]) == len(layout["pairs"])


def test_each_group_lists_its_own_runs_with_real_data_above_the_bound(util_report):
    _, report = read_report(util_report)
    assert [entry["runs"] for entry in report["groups"].values()] == [["0426-traj5"], ["0426-traj2"]]
    for run in report["runs"]:
        # Real flights: errors of decimetres, above the LOS bound; residuals wider than the filter's σ.
        assert 0.05 < run["rmse_m"] < 1.0 and run["rmse_to_bound_ratio"] > 1
        assert run["tdoa_residual_robust_std_m"] > run["bound_sigma_m"]
        assert run["tdoa_residual_window_m"] >= 6 * run["bound_sigma_m"]


def test_recoveries_are_listed_with_cause_and_action(tmp_path, util_judgements):
    recovered = dataclasses.replace(util_judgements[0], recoveries=[
        {"time_s": util_judgements[0].span_s[0] + 5.0, "cause": "IMU time jump of -9.99 s", "action": "restarted"}])
    index = write_report(tmp_path / "report", [recovered])
    page, report = read_report(index)
    assert page.cells[recovered.name]["recoveries"] == "1"
    assert "IMU time jump of -9.99 s" in index.read_text() and "restarted" in index.read_text()
    assert report["runs"][0]["recoveries"] == recovered.recoveries


def test_a_second_report_replaces_the_first_without_leftovers(tmp_path, util_judgements):
    output_dir = tmp_path / "report"
    write_report(output_dir, util_judgements)
    index = write_report(output_dir, util_judgements[1:])
    page, _ = read_report(index)
    assert sorted(path.name for path in (output_dir / "figures").iterdir()) == sorted(
        source.removeprefix("figures/") for source in page.images)
    assert sorted(path.name for path in tmp_path.iterdir()) == ["report"]


def test_a_report_that_fails_midway_leaves_the_previous_one_whole(tmp_path, util_judgements, monkeypatch):
    output_dir = tmp_path / "report"
    index = write_report(output_dir, util_judgements[:1])
    before = index.read_text()

    def failing_chart(*_):
        raise OSError("No space left on device")

    monkeypatch.setattr(report_module, "draw_group", failing_chart)
    with pytest.raises(OSError):
        write_report(output_dir, util_judgements)
    assert index.read_text() == before
    assert sorted(path.name for path in tmp_path.iterdir()) == ["report"]


def test_a_directory_holding_other_files_is_refused_untouched(tmp_path, util_judgements):
    (tmp_path / "thesis.tex").write_text("mine")
    with pytest.raises(ConfigurationError, match="holds other files"):
        write_report(tmp_path, util_judgements)
    assert sorted(path.name for path in tmp_path.iterdir()) == ["thesis.tex"]


def test_nothing_to_report_is_an_error():
    with pytest.raises(ValueError, match="nothing to report"):
        write_report("unused", [])


def test_what_failed_is_reported_with_its_reason_even_with_nothing_judged(tmp_path):
    failure = "five emulated agents at once: hallway_out_and_back (agent_2): no estimate in the scored span"
    index = write_report(tmp_path / "report", [], failures=[failure])
    assert json.loads((tmp_path / "report" / "report.json").read_text())["failures"] == [failure]
    assert f"<li>{failure}</li>" in index.read_text()
