"""Replay plot: the trajectory over the anchors, and the error with its ±3σ envelope."""

from __future__ import annotations

import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from uwb_common.core.anchors import AnchorConstellation
from uwb_eskf.core.metrics import truth_at


def plot_replay(path: pathlib.Path, time_s: np.ndarray, position_m: np.ndarray, covariance_m2: np.ndarray,
                truth: np.ndarray | None, anchors: AnchorConstellation) -> None:
    figure, axes = plt.subplots(1, 2, figsize=(14, 6))
    trajectory_axes = axes[0]
    trajectory_axes.scatter(*anchors.positions_m[:, :2].T, marker="^", color="k", label="anchors")
    for anchor_id, (x, y, _) in zip(anchors.ids, anchors.positions_m, strict=True):
        trajectory_axes.annotate(str(anchor_id), (x, y), textcoords="offset points", xytext=(4, 4))
    if truth is not None:
        trajectory_axes.plot(truth[:, 1], truth[:, 2], color="tab:green", lw=1, label="truth")
    trajectory_axes.plot(position_m[:, 0], position_m[:, 1], color="tab:blue", lw=0.8, label="estimate")
    trajectory_axes.set(xlabel="x [m]", ylabel="y [m]", title="trajectory (top view)", aspect="equal")
    trajectory_axes.legend(loc="best")  # a fixed corner hid anchors
    error_axes = axes[1]
    if truth is not None and len(time_s):
        error = position_m - truth_at(time_s, truth)
        for axis, (name, colour) in enumerate(zip("xyz", ("tab:red", "tab:green", "tab:blue"), strict=True)):
            sigma3 = 3 * np.sqrt(covariance_m2[:, axis, axis])
            error_axes.plot(time_s, error[:, axis], color=colour, lw=0.8, label=f"{name} error")
            error_axes.fill_between(time_s, -sigma3, sigma3, color=colour, alpha=0.15, label=f"±3σ {name}")
        error_axes.set(title="error against truth")
    else:
        for axis, name in enumerate("xyz"):
            error_axes.plot(time_s, 3 * np.sqrt(covariance_m2[:, axis, axis]), lw=0.8, label=f"3σ {name}")
        error_axes.set(title="no truth in the bag: 3σ only")
    error_axes.set(xlabel="time [s]", ylabel="[m]")
    error_axes.legend(loc="upper right", ncol=2, fontsize="small")
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=100)
    plt.close(figure)
