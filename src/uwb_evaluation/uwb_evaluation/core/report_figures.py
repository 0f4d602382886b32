"""The report's figures: one per run, one per group, drawn with matplotlib's object API on the
Agg canvas (no display, no pyplot state), as `uwb_placement.core.heatmap` draws its heatmaps."""

from __future__ import annotations

import pathlib

import numpy as np
from matplotlib.figure import Figure
from scipy.stats import norm

from uwb_evaluation.core.judgement import RunJudgement, residual_statistics

DPI = 100
# The residual histogram's window: ±6σ of the assumed noise, or ±4 robust std when the data are
# wider than assumed, so the bulk is drawn at a readable scale and the metre-level outliers of
# real data (counted, not drawn) do not squeeze it into one bar.
WINDOW_SIGMAS, WINDOW_ROBUST_STDS = 6.0, 4.0
HISTOGRAM_BINS = 60
# The error axis ends above this percentile of the error (or the bound's top), so one spike
# does not flatten the rest; the clipped peak is written on the plot.
ERROR_AXIS_PERCENTILE = 99.5
ESTIMATE_COLOUR, TRUTH_COLOUR, BOUND_COLOUR, RECOVERY_COLOUR = "tab:blue", "tab:green", "tab:orange", "tab:red"


def residual_window_m(judgement: RunJudgement) -> float:
    """Half width of the residual histogram's window (m)."""
    robust_std_m = residual_statistics(judgement.tdoa_residual_m, judgement.bound.sigma_m)["tdoa_residual_robust_std_m"]
    return max(WINDOW_SIGMAS * judgement.bound.sigma_m, WINDOW_ROBUST_STDS * (robust_std_m or 0.0))


def draw_run(judgement: RunJudgement, path: pathlib.Path) -> None:
    """Three panels: the path against the truth (top view), the error over time with the bound
    along the true path, and the TDOA residuals against N(0, σ²)."""
    figure = Figure(figsize=(16.0, 4.8), dpi=DPI, layout="constrained")
    path_axes, error_axes, residual_axes = figure.subplots(1, 3, width_ratios=(1.0, 1.5, 1.1))
    _draw_paths(path_axes, judgement)
    _draw_error_and_bound(error_axes, judgement)
    _draw_residuals(residual_axes, judgement)
    figure.suptitle(f"{judgement.name} ({judgement.group})", fontsize=11)
    figure.savefig(path)


def _draw_paths(axes, judgement: RunJudgement) -> None:
    start_s, end_s = judgement.span_s
    anchors = judgement.bound.anchors
    axes.scatter(*anchors.positions_m[:, :2].T, marker="^", color="black", s=30, label="anchors", zorder=3)
    for anchor_id, (x, y, _) in zip(anchors.ids, anchors.positions_m, strict=True):
        axes.annotate(str(anchor_id), (x, y), textcoords="offset points", xytext=(3, 3), fontsize=7)
    truth = judgement.truth
    in_span = (truth.time_s >= start_s) & (truth.time_s <= end_s)
    axes.plot(*truth.position_m[in_span, :2].T, color=TRUTH_COLOUR, lw=1.2, label="truth")
    estimate = judgement.estimate
    in_span = (estimate.time_s >= start_s) & (estimate.time_s <= end_s)
    axes.plot(*estimate.position_m[in_span, :2].T, color=ESTIMATE_COLOUR, lw=0.8, label="estimate")
    axes.set(xlabel="x (m)", ylabel="y (m)", title="path in the scored span (top view)", aspect="equal")
    axes.legend(loc="best", fontsize="small")


def _draw_error_and_bound(axes, judgement: RunJudgement) -> None:
    start_s = judgement.span_s[0]
    error_m = judgement.error_m
    axes.plot(judgement.error_time_s - start_s, error_m, color=ESTIMATE_COLOUR, lw=0.7,
              label="position error ‖estimate − truth‖")
    bound_m = np.where(np.isfinite(judgement.bound_m), judgement.bound_m, np.nan)  # gaps: unobservable
    axes.plot(judgement.bound_time_s - start_s, bound_m, color=BOUND_COLOUR, lw=1.8,
              label=f"RMSE bound √M ({judgement.bound.label})")
    for k, recovery in enumerate(judgement.recoveries):
        axes.axvline(recovery["time_s"] - start_s, color=RECOVERY_COLOUR, ls="--", lw=1.0,
                     label="recovery" if k == 0 else None)
    finite_bound_m = bound_m[np.isfinite(bound_m)]
    tops = [np.percentile(error_m, ERROR_AXIS_PERCENTILE)] if error_m.size else []
    tops += [finite_bound_m.max()] if finite_bound_m.size else []
    if tops:
        top_m = 1.15 * max(tops)
        axes.set_ylim(0.0, top_m)
        if error_m.size and error_m.max() > top_m:
            axes.text(0.01, 0.97, f"peaks up to {error_m.max():.2f} m clipped", transform=axes.transAxes,
                      va="top", fontsize=8)
    axes.set(xlabel="time since the span's start (s)", ylabel="m", title="error and bound along the true path")
    axes.legend(loc="upper right", fontsize="small")


def _draw_residuals(axes, judgement: RunJudgement) -> None:
    residual_m, sigma_m = judgement.tdoa_residual_m, judgement.bound.sigma_m
    axes.set(xlabel="TDOA residual, measured − true (m)", ylabel="density (1/m)")
    if not residual_m.size:
        axes.set_title("TDOA residuals: no TDOA in the span")
        return
    window_m = residual_window_m(judgement)
    edges_m = np.linspace(-window_m, window_m, HISTOGRAM_BINS + 1)
    # Density over all residuals, so the bars are comparable with the N(0, σ²) curve and their
    # area is the share inside the window.
    weights = np.full(residual_m.size, 1.0 / (residual_m.size * (edges_m[1] - edges_m[0])))
    axes.hist(residual_m, bins=edges_m, weights=weights, color=ESTIMATE_COLOUR, alpha=0.6,
              label=f"{residual_m.size} residuals")
    grid_m = np.linspace(-window_m, window_m, 400)
    axes.plot(grid_m, norm.pdf(grid_m, 0.0, sigma_m), color="black", lw=1.5, label=f"N(0, σ²), σ = {sigma_m:.3f} m")
    outside = float(np.mean(np.abs(residual_m) > window_m))
    axes.set_title(f"TDOA residuals: {outside:.1%} outside ±{window_m:.2f} m (not drawn)")
    axes.legend(loc="upper right", fontsize="small")


def draw_group(group: str, summaries: list[dict], path: pathlib.Path) -> None:
    """The paper's Fig. 4: per run the measured RMSE beside the bound's RMS along the same path,
    their ratio under the run's name; with several runs, the mean RMSE and its ±1 std band."""
    names = [summary["name"] for summary in summaries]
    rmse_m = np.array([_or_nan(summary["rmse_m"]) for summary in summaries])
    bound_m = np.array([_or_nan(summary["bound_rms_m"]) for summary in summaries])
    figure = Figure(figsize=(max(7.0, 1.1 * len(names) + 2.5), 4.2), dpi=DPI, layout="constrained")
    axes = figure.subplots()
    positions = np.arange(len(names))
    width = 0.38
    axes.bar(positions - width / 2, rmse_m, width, color=ESTIMATE_COLOUR, label="measured RMSE")
    axes.bar(positions + width / 2, bound_m, width, color=BOUND_COLOUR, label="bound √M, RMS along the true path")
    finite_rmse_m = rmse_m[np.isfinite(rmse_m)]
    if finite_rmse_m.size > 1:
        mean_m, std_m = finite_rmse_m.mean(), finite_rmse_m.std()
        axes.axhline(mean_m, color=ESTIMATE_COLOUR, ls="--", lw=1.0, label=f"mean RMSE {mean_m:.3f} m")
        axes.axhspan(mean_m - std_m, mean_m + std_m, color=ESTIMATE_COLOUR, alpha=0.12, label=f"±1 std ({std_m:.3f} m)")
    # The ratio under each run's name: above the bars it would cross the mean's line.
    labels = [name if summary["rmse_to_bound_ratio"] is None else f"{name}\n×{summary['rmse_to_bound_ratio']:.2f}"
              for name, summary in zip(names, summaries, strict=True)]
    axes.set_xticks(positions, labels, rotation=30 if len(names) > 4 else 0, ha="right" if len(names) > 4 else "center")
    axes.set_xlim(-0.75, len(names) - 0.25)  # one run's bars stay bars, not a wall
    axes.set_ylim(0.0, 1.3 * max(np.nanmax(np.fmax(rmse_m, bound_m), initial=0.0), 1e-3))
    axes.set_ylabel("m")
    axes.set_title(f"{group}: RMSE against the bound (ratio RMSE / bound under each run)", fontsize=10)
    axes.legend(loc="upper left", fontsize="small", ncol=2)
    figure.savefig(path)


def _or_nan(value: float | None) -> float:
    return np.nan if value is None else value
