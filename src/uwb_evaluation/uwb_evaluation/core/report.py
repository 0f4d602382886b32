"""The evaluation report: one static page (`index.html`), its PNG figures (`figures/`) and the
same numbers as JSON (`report.json`), for judged runs in groups and the anchor layouts behind them.

Per group: a table of every run's figures (RMSE, p95, the bound's mean and RMS along the true
path, their ratio, TDOA residuals, rejections, recoveries), the RMSE-against-bound bar chart (the
paper's Fig. 4) and the recoveries; per run: the path against the truth, the error over time
with the bound at the true positions, and the TDOA residual histogram against the N(0, σ²) the
filter assumes (its Fig. 8b). Per layout: the bound heatmap of `uwb_placement`.

The page needs nothing but its folder (relative image paths, inline style, no script). The
whole folder is built beside `output_dir` and renamed onto it when complete, so a crash leaves
the previous report or none, never half of one.
"""

from __future__ import annotations

import html
import json
import math
import pathlib
import re
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from uwb_common.core.anchors import AnchorConstellation
from uwb_common.core.errors import ConfigurationError
from uwb_common.core.output_files import directory_written_atomically
from uwb_evaluation.core.judgement import RunJudgement, group_summary
from uwb_evaluation.core.report_figures import draw_group, draw_run, residual_window_m
from uwb_placement.core.environment import Environment
from uwb_placement.core.heatmap import compute_heatmap, render_heatmap_png
from uwb_placement.core.pairs import pair_indices

FIGURES = "figures"
INDEX, REPORT_JSON = "index.html", "report.json"
# What a previous report left in its folder: only such a folder is replaced.
REPORT_ENTRIES = {FIGURES, INDEX, REPORT_JSON}


@dataclass(frozen=True)
class Layout:
    """An anchor layout, drawn as its bound heatmap at `height_m`."""

    name: str
    environment: Environment
    anchors: AnchorConstellation
    pairs: list[tuple[int, int]]  # anchor ids
    sigma_m: float  # LOS TDOA noise std of the bound
    target_bound_m: float | None = None  # the mean bound the design aimed for
    mean_bound_m: float | None = None  # the mean bound the design reached over its sample points
    height_m: float = 1.5  # as `placement heatmap`
    resolution_m: float = 0.1


def write_report(output_dir: pathlib.Path, judgements: list[RunJudgement], layouts: Sequence[Layout] = (),
                 title: str = "UWB TDOA localisation: system evaluation",
                 notes: Mapping[str, str] | None = None, failures: Sequence[str] = ()) -> pathlib.Path:
    """Write the report into `output_dir` (replacing an earlier report there); returns index.html's path.
    `failures`: what could not be judged, each with its reason, listed first.
    ConfigurationError when `output_dir` holds something else; ValueError when there is nothing to report."""
    output_dir = pathlib.Path(output_dir)
    if not judgements and not layouts and not failures:
        raise ValueError("nothing to report: no judged run and no layout")
    check_report_directory(output_dir)
    notes = dict(notes or {})
    with directory_written_atomically(output_dir) as staging:
        (staging / FIGURES).mkdir(parents=True)
        runs = [_run_entry(judgement, k, staging) for k, judgement in enumerate(judgements)]
        groups = _group_entries(runs, judgements, staging)
        layout_entries = [_layout_entry(layout, k, staging) for k, layout in enumerate(layouts)]
        report = {"title": title, "notes": notes, "failures": list(failures), "groups": groups, "runs": runs,
                  "layouts": layout_entries}
        (staging / REPORT_JSON).write_text(json.dumps(_finite_or_none(report), indent=2) + "\n")
        (staging / INDEX).write_text(render_html(title, notes, groups, runs, layout_entries, failures))
        # Last, so that the rename cannot fail on an existing folder; the old one goes once the new is in place.
        retired = _set_aside(output_dir)
    if retired is not None:
        shutil.rmtree(retired, ignore_errors=True)
    return output_dir / INDEX


def check_report_directory(output_dir: pathlib.Path) -> None:
    """ConfigurationError unless `output_dir` is absent, empty or an earlier report (call before the work)."""
    if output_dir.exists() and not output_dir.is_dir():
        raise ConfigurationError(f"report directory {output_dir} is a file")
    if output_dir.is_dir():
        foreign = sorted(entry.name for entry in output_dir.iterdir() if entry.name not in REPORT_ENTRIES)
        if foreign:
            raise ConfigurationError(f"report directory {output_dir} holds other files ({', '.join(foreign[:3])}); "
                                     "give a new or empty directory")


def _set_aside(output_dir: pathlib.Path) -> pathlib.Path | None:
    if not output_dir.exists():
        return None
    retired = output_dir.with_name(f".{output_dir.name}.old")
    shutil.rmtree(retired, ignore_errors=True)
    output_dir.rename(retired)
    return retired


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", text).strip("-") or "unnamed"


def _run_entry(judgement: RunJudgement, index: int, staging: pathlib.Path) -> dict:
    figure = f"{FIGURES}/run{index:02d}-{_slug(judgement.name)}.png"
    draw_run(judgement, staging / figure)
    return {**judgement.summary(), "tdoa_residual_window_m": residual_window_m(judgement), "figure": figure}


def _group_entries(runs: list[dict], judgements: list[RunJudgement], staging: pathlib.Path) -> dict:
    groups = group_summary(judgements)
    for index, (group, entry) in enumerate(groups.items()):
        figure = f"{FIGURES}/group{index:02d}-{_slug(group)}-rmse-vs-bound.png"
        draw_group(group, [run for run in runs if run["group"] == group], staging / figure)
        entry["figure"] = figure
    return groups


def _layout_entry(layout: Layout, index: int, staging: pathlib.Path) -> dict:
    rows = pair_indices(layout.pairs, layout.anchors.ids)
    heatmap = compute_heatmap(layout.environment, layout.anchors.positions_m, rows, layout.sigma_m, layout.height_m,
                              layout.resolution_m)
    figure = f"{FIGURES}/layout{index:02d}-{_slug(layout.name)}-heatmap.png"
    render_heatmap_png(heatmap, layout.environment, layout.anchors.positions_m, layout.anchors.ids, rows,
                       staging / figure)
    return {
        "name": layout.name, "environment": layout.environment.name, "anchors": len(layout.anchors),
        "pairs": [list(pair) for pair in layout.pairs], "sigma_m": layout.sigma_m,
        "target_bound_m": layout.target_bound_m, "mean_bound_m": layout.mean_bound_m,
        "heatmap": {"height_m": layout.height_m, "resolution_m": layout.resolution_m, **heatmap.summary()},
        "figure": figure,
    }


def _finite_or_none(value):
    """JSON has no NaN or infinity: those become null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {key: _finite_or_none(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [_finite_or_none(item) for item in value]
    return value


# --- the page ---------------------------------------------------------------------------------------------------

STYLE = """
body { font-family: sans-serif; margin: 1.5em auto; max-width: 1650px; padding: 0 1em; color: #222; }
h1 { font-size: 1.6em; } h2 { margin-top: 2em; border-bottom: 1px solid #ccc; } h3 { margin-top: 1.5em; }
table { border-collapse: collapse; margin: 0.8em 0; font-size: 0.9em; }
th, td { border: 1px solid #bbb; padding: 0.25em 0.6em; }
th { background: #eee; } td.number { text-align: right; font-variant-numeric: tabular-nums; }
tbody tr:nth-child(even) { background: #f7f7f7; }
figure { margin: 1em 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.9em; color: #444; max-width: 1100px; }
dt { font-weight: bold; } dd { margin: 0 0 0.5em 1.5em; }
"""

# (header, summary key, format): the runs' table; a None value shows as "–".
RUN_COLUMNS = (
    ("estimates scored", "n_estimates_scored", "{:d}"),
    ("RMSE (m)", "rmse_m", "{:.3f}"),
    ("p95 error (m)", "p95_error_m", "{:.3f}"),
    ("max error (m)", "max_error_m", "{:.3f}"),
    ("bound mean (m)", "bound_mean_m", "{:.3f}"),
    ("bound RMS (m)", "bound_rms_m", "{:.3f}"),
    ("RMSE / bound RMS", "rmse_to_bound_ratio", "{:.2f}"),
    ("bound unobservable points", "bound_unobservable_points", "{:d}"),
    ("residual median (m)", "tdoa_residual_median_m", "{:.3f}"),
    ("residual robust std (m)", "tdoa_residual_robust_std_m", "{:.3f}"),
    ("residuals beyond 3σ", "tdoa_residual_share_beyond_3_sigma", "{:.1%}"),
    ("TDOA", "n_tdoa", "{:d}"),
    ("rejected TDOA", "n_tdoa_rejected", "{:d}"),
)
LAYOUT_COLUMNS = (
    ("environment", "environment", "{}"),
    ("anchors", "anchors", "{:d}"),
    ("σ (m)", "sigma_m", "{:.3f}"),
    ("target mean bound (m)", "target_bound_m", "{:.3f}"),
    ("design's mean bound (m)", "mean_bound_m", "{:.3f}"),
    ("heatmap mean bound (m)", "heatmap_mean_rmse_m", "{:.3f}"),
    ("unobservable cells", "heatmap_unobservable_cells", "{:d}"),
)


def format_cell(value, pattern: str) -> str:
    return "–" if value is None else pattern.format(value)


def render_html(title: str, notes: Mapping[str, str], groups: dict, runs: list[dict], layouts: list[dict],
                failures: Sequence[str] = ()) -> str:
    parts = [f"<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{_e(title)}</title>\n"
             f"<style>{STYLE}</style>\n</head>\n<body>\n<h1>{_e(title)}</h1>\n"]
    if failures:
        parts.append("<section id=\"failures\"><h2>Failed</h2>\n<ul>\n"
                     + "".join(f"<li>{_e(failure)}</li>\n" for failure in failures) + "</ul></section>\n")
    if notes:
        parts.append("<dl class=\"notes\">\n" + "".join(f"<dt>{_e(key)}</dt><dd>{_e(text)}</dd>\n"
                                                        for key, text in notes.items()) + "</dl>\n")
    sections = [(group, f"group-{_slug(group)}") for group in groups] + ([("Anchor layouts", "layouts")]
                                                                          if layouts else [])
    parts.append("<nav><ul>\n" + "".join(f"<li><a href=\"#{anchor}\">{_e(name)}</a></li>\n"
                                         for name, anchor in sections) + "</ul></nav>\n")
    for group, entry in groups.items():
        parts.append(_group_section(group, entry, [run for run in runs if run["group"] == group]))
    if layouts:
        parts.append(_layouts_section(layouts))
    parts.append("</body>\n</html>\n")
    return "".join(parts)


def _group_section(group: str, entry: dict, runs: list[dict]) -> str:
    header = "".join(f"<th>{_e(name)}</th>" for name, _, _ in RUN_COLUMNS)
    rows = "".join(
        f"<tr data-run=\"{_e(run['name'])}\"><th>{_e(run['name'])}</th>"
        + "".join(f"<td class=\"number\" data-key=\"{key}\">{format_cell(run[key], pattern)}</td>"
                  for _, key, pattern in RUN_COLUMNS)
        + f"<td class=\"number\" data-key=\"recoveries\">{len(run['recoveries'])}</td></tr>\n"
        for run in runs)
    return (
        f"<section id=\"group-{_slug(group)}\">\n<h2>{_e(group)}</h2>\n{_group_summary_line(group, entry, runs)}"
        f"<table class=\"runs\" data-group=\"{_e(group)}\">\n<thead><tr><th>run</th>{header}<th>recoveries</th>"
        f"</tr></thead>\n<tbody>\n{rows}</tbody>\n</table>\n"
        + _figure(entry["figure"], f"{group}: RMSE against the bound per run",
                  "Per run, the measured position RMSE over the scored span (blue) beside the RMS of the RMSE bound "
                  "√M at the true positions of the same span (orange), their ratio under the run's name; with several "
                  "runs the dashed line and band are the mean RMSE and its ±1 std spread (the paper's Fig. 4).")
        + _recoveries(runs)
        + "".join(_run_subsection(run) for run in runs)
        + "</section>\n")


def _group_summary_line(group: str, entry: dict, runs: list[dict]) -> str:
    def value(key: str, pattern: str) -> str:
        return f"<span data-key=\"{key}\">{format_cell(entry[key], pattern)}</span>"

    several = len(runs) > 1  # one run has no mean or spread to speak of
    rmse = (f"RMSE mean {value('mean_rmse_m', '{:.3f}')} m, spread (std) {value('std_rmse_m', '{:.3f}')} m"
            if several else f"RMSE {value('mean_rmse_m', '{:.3f}')} m")
    ratio = f"RMSE over the bound's RMS{', mean' if several else ''} {value('mean_rmse_to_bound_ratio', '{:.2f}')}"
    bounds = sorted({f"{run['bound_label']} (σ = {run['bound_sigma_m']:.3f} m)" for run in runs})
    return (f"<p class=\"group-summary\" data-group=\"{_e(group)}\">{len(runs)} run(s); {rmse}; {ratio}. "
            f"Bound: {_e('; '.join(bounds))}.</p>\n")


def _recoveries(runs: list[dict]) -> str:
    rows = "".join(f"<tr><th>{_e(run['name'])}</th><td class=\"number\">{event['time_s']:.3f}</td>"
                   f"<td>{_e(str(event['cause']))}</td><td>{_e(str(event['action']))}</td></tr>\n"
                   for run in runs for event in run["recoveries"])
    if not rows:
        return "<p class=\"recoveries\">Recoveries: none in these runs.</p>\n"
    return ("<h3>Recoveries</h3>\n<table class=\"recoveries\">\n<thead><tr><th>run</th><th>time (s)</th><th>cause</th>"
            f"<th>action</th></tr></thead>\n<tbody>\n{rows}</tbody>\n</table>\n")


def _run_subsection(run: dict) -> str:
    start_s, end_s = run["span_s"]
    caption = (f"Left: the estimated path (blue) against the truth (green), top view, anchors as triangles, over the "
               f"scored span {start_s:.1f}–{end_s:.1f} s. Middle: the position error at every estimate and the RMSE "
               f"bound √M ({run['bound_label']}) at the true position every 0.1 s; gaps in the bound are unobservable "
               f"points, dashed red lines recoveries. Right: every TDOA's residual against the truth as a density "
               f"over all {run['n_tdoa']} of them, within ±{run['tdoa_residual_window_m']:.2f} m, against the "
               f"N(0, σ²) the filter assumes (σ = {run['bound_sigma_m']:.3f} m).")
    return f"<h3>{_e(run['name'])}</h3>\n" + _figure(run["figure"], f"{run['name']}: path, error, residuals", caption)


def _layouts_section(layouts: list[dict]) -> str:
    header = "".join(f"<th>{_e(name)}</th>" for name, _, _ in LAYOUT_COLUMNS)
    rows = ""
    for layout in layouts:
        values = {**layout, "heatmap_mean_rmse_m": layout["heatmap"]["mean_rmse_m"],
                  "heatmap_unobservable_cells": layout["heatmap"]["unobservable_cells"]}
        rows += (f"<tr data-layout=\"{_e(layout['name'])}\"><th>{_e(layout['name'])}</th>"
                 + "".join(f"<td class=\"number\" data-key=\"{key}\">{format_cell(values[key], pattern)}</td>"
                           for _, key, pattern in LAYOUT_COLUMNS)
                 + f"<td class=\"number\" data-key=\"pairs\">{len(layout['pairs'])}</td></tr>\n")
    figures = "".join(
        _figure(layout["figure"], f"{layout['name']}: bound heatmap",
                f"{layout['name']}: the RMSE bound √M over the free space at z = {layout['heatmap']['height_m']:.2f} m "
                f"({layout['heatmap']['resolution_m']:.2f} m cells) for its {layout['anchors']} anchors (orange, "
                f"height in brackets) and {len(layout['pairs'])} pairs (white lines), σ = {layout['sigma_m']:.3f} m; "
                "grey: obstacles at that height, hatched: obstacles below or above it, red: unobservable cells.")
        for layout in layouts)
    return ("<section id=\"layouts\">\n<h2>Anchor layouts</h2>\n<table class=\"layouts\">\n<thead><tr><th>layout</th>"
            f"{header}<th>pairs</th></tr></thead>\n<tbody>\n{rows}</tbody>\n</table>\n{figures}</section>\n")


def _figure(source: str, alt: str, caption: str) -> str:
    return (f"<figure>\n<img src=\"{_e(source)}\" alt=\"{_e(alt)}\">\n<figcaption>{_e(caption)}</figcaption>\n"
            "</figure>\n")


def _e(text: str) -> str:
    return html.escape(text, quote=True)
