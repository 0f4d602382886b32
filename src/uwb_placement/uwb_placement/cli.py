"""`placement`: evaluate an anchor layout or optimize one, from the command line (no ROS).

```
placement evaluate --environment ENV.yaml --anchors ANCHORS.yaml --pairs ring|disjoint|all|0-1,2-3
                   [--sigma 0.1] [--height 1.5] [--resolution 0.1] [--region=XMIN,XMAX,YMIN,YMAX]
                   [--samples NAME] [--uniform-crb] --report REPORT.json [--png HEATMAP.png]
placement optimize --environment ENV.yaml [--target 0.20] [--max-anchors N] [--seed S]
                   [--pairs disjoint|ring|all] [--samples NAME[:WEIGHT],...] [--restarts R]
                   [--budget-s 120] [--workers N] --output ANCHORS.yaml
                   --report REPORT.json [--png HEATMAP.png]
```

`--samples` names one sample set of the environment, a union of several, or several with
weights (`trajectory,cafeteria_loop:2`): `optimize` then designs for all of them, and meets
the target only when every set's mean bound does.

Reports (JSON): `mean_rmse_m` is the mean bound over the heatmap grid's observable cells for
`evaluate` and the optimized objective over the sample sets for `optimize`; both carry the
sample sets' per-point bounds and distribution, and the heatmap's unobservable cells;
`optimize` adds the anchors, pairs, the bound against the number of pairs with what each
count's searches found (their spread), the floor no layout of that count can beat, and
whether the budget ended the search.
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib
import sys
import time
from dataclasses import asdict, replace

import numpy as np

from uwb_common.core.anchors import AnchorConstellation, anchors_yaml, load_anchors
from uwb_common.core.arguments import finite_number, path_argument, positive_number
from uwb_common.core.command import run_command
from uwb_common.core.output_files import check_writable, write_text_atomically, written_atomically
from uwb_placement.arguments import sigma_argument
from uwb_placement.core.bound import evaluate_bound, summarise
from uwb_placement.core.environment import load_environment
from uwb_placement.core.heatmap import Heatmap, compute_heatmap, render_heatmap_png
from uwb_placement.core.optimizer import OptimizerProgress, OptimizerSettings, PlacementResult, optimize_placement
from uwb_placement.core.pairs import PAIR_SET_KINDS, pair_indices, pairs_for
from uwb_placement.core.samples import SampleSelection
from uwb_placement.core.workload import admit, describe_duration


def _region(text: str) -> tuple[float, float, float, float]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 4 or not (math.isfinite(sum(values)) and values[0] < values[1] and values[2] < values[3]):
        raise argparse.ArgumentTypeError(f"expected XMIN,XMAX,YMIN,YMAX (m) with min < max, got '{text}'")
    return values


def _integer(low: int, high: int | None = None):
    """argparse type: an integer in [low, high] (no upper bound when high is None)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
        if value < low or (high is not None and value > high):
            raise argparse.ArgumentTypeError(f"must be within {low}..{high if high is not None else ''}, got {value}")
        return value
    return parse


# Each restart is a whole search: more than the node's `restarts` parameter allows is a typo.
MAX_RESTARTS = 100
MAX_WORKERS = 256


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="placement", description=__doc__.split("\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    for name, help_text in (("evaluate", "bound and heatmap of a given anchor layout"),
                            ("optimize", "choose anchor count and positions for a target bound")):
        command = commands.add_parser(name, help=help_text)
        command.add_argument("--environment", required=True, type=path_argument, help="environment YAML")
        command.add_argument("--sigma", type=sigma_argument, default=0.1, help="LOS TDOA noise std (m), default 0.1")
        command.add_argument("--height", type=finite_number, default=1.5, help="heatmap height (m), default 1.5")
        command.add_argument("--resolution", type=positive_number, default=0.1,
                             help="heatmap cell size (m), default 0.1")
        command.add_argument("--region", type=_region, help="heatmap region XMIN,XMAX,YMIN,YMAX (default: rooms)")
        command.add_argument("--samples", help="sample set(s) of the environment, NAME or NAME[:WEIGHT],... "
                                               "(default: its default_samples)")
        command.add_argument("--report", required=True, type=path_argument, help="JSON report to write")
        command.add_argument("--png", type=path_argument, help="heatmap picture to write")
        if name == "evaluate":
            command.add_argument("--anchors", required=True, type=path_argument, help="anchor constellation YAML")
            command.add_argument("--pairs", required=True, help=f"{'|'.join(PAIR_SET_KINDS)} or ids like 0-1,2-3")
            command.add_argument("--uniform-crb", action="store_true",
                                 help="use the uniform CRB (adds the bias gradient) instead of Tr J⁻¹ + ‖b‖²")
        else:
            command.add_argument("--pairs", choices=PAIR_SET_KINDS, default="disjoint", help="pair set kind")
            command.add_argument("--target", type=positive_number, default=0.20,
                                 help="target mean bound (m), default 0.20")
            command.add_argument("--max-anchors", type=int, default=16, help="most anchors to use, default 16")
            command.add_argument("--restarts", type=_integer(0, MAX_RESTARTS), default=OptimizerSettings.restarts,
                                 help=f"random starts searched per anchor count (0..{MAX_RESTARTS}), default "
                                      f"{OptimizerSettings.restarts}")
            command.add_argument("--budget-s", type=positive_number,
                                 help="wall-clock time the search may take (s); searches still running then end "
                                      f"with their best so far (default {OptimizerSettings.budget_s:g}, at most "
                                      "--max-duration-s)")
            command.add_argument("--workers", type=_integer(0, MAX_WORKERS), default=0,
                                 help="processes for the searches (default 0: one per core)")
            command.add_argument("--seed", type=_integer(0), default=0, help="random seed (results are deterministic)")
            command.add_argument("--output", required=True, type=path_argument, help="anchor YAML to write")
            command.add_argument("--max-memory-mb", type=_integer(1), help="refuse a run estimated to need more "
                                 "(default: 80%% of the memory available)")
            command.add_argument("--max-duration-s", type=positive_number, default=3600.0,
                                 help="refuse a run estimated to take at least this long here (default 3600)")
    return parser


def _heatmap_section(heatmap: Heatmap, region) -> dict:
    return {"height_m": heatmap.height_m, "resolution_m": heatmap.resolution_m,
            "region_m": list(heatmap.extent_m()) if region is None else list(region), **heatmap.summary()}


def _samples_section(selection: SampleSelection, result) -> dict:
    """The sample points' bounds, and each set's share of the objective and mean (capped) bound."""
    sets = [{"name": name, "weight": weight, "points": len(points),
             "mean_rmse_m": float(np.minimum(values, OptimizerSettings.cap_m).mean())}
            for name, weight, points, values in zip(selection.names, selection.weights, selection.points_per_set,
                                                     selection.per_set(result.rmse_m), strict=True)]
    return {"name": selection.describe(), "sets": sets, **summarise(result),
            "points_m": np.round(selection.points_m, 4).tolist(),
            "rmse_m": [None if not np.isfinite(v) else round(float(v), 5) for v in result.rmse_m]}


def _evaluate(arguments: argparse.Namespace) -> dict:
    environment = load_environment(arguments.environment)
    constellation = load_anchors(arguments.anchors)
    pairs = pair_indices(pairs_for(arguments.pairs, constellation.ids), constellation.ids)
    selection = environment.selection(arguments.samples)
    samples_result = evaluate_bound(environment, selection.points_m, constellation.positions_m, pairs,
                                    arguments.sigma, uniform=arguments.uniform_crb)
    heatmap = compute_heatmap(environment, constellation.positions_m, pairs, arguments.sigma, arguments.height,
                              arguments.resolution, arguments.region, uniform=arguments.uniform_crb)
    if arguments.png:
        with written_atomically(arguments.png) as png:
            render_heatmap_png(heatmap, environment, constellation.positions_m, constellation.ids, pairs, png)
    heatmap_section = _heatmap_section(heatmap, arguments.region)
    return {
        "command": "evaluate", "environment": environment.name, "anchors_file": str(arguments.anchors),
        "pairs": [list(pair) for pair in pairs_for(arguments.pairs, constellation.ids)], "sigma_m": arguments.sigma,
        "bound": "uniform_crb" if arguments.uniform_crb else "trace_inverse_fisher_plus_bias",
        "mean_rmse_m": heatmap_section["mean_rmse_m"], "unobservable_cells": heatmap_section["unobservable_cells"],
        "heatmap": heatmap_section, "samples": _samples_section(selection, samples_result),
    }


def _optimize(arguments: argparse.Namespace) -> dict:
    environment = load_environment(arguments.environment)
    settings = OptimizerSettings(sigma_m=arguments.sigma, pair_kind=arguments.pairs, target_rmse_m=arguments.target,
                                 max_anchors=arguments.max_anchors, restarts=arguments.restarts, seed=arguments.seed,
                                 budget_s=arguments.budget_s or min(OptimizerSettings.budget_s,
                                                                    arguments.max_duration_s),
                                 workers=arguments.workers)
    selection = environment.selection(arguments.samples)
    workload, seconds_per_term = admit(environment, selection.points_m, settings,
                                       arguments.max_memory_mb and arguments.max_memory_mb * 1e6,
                                       arguments.max_duration_s)
    settings = replace(settings, workers=workload.workers)
    least = describe_duration(workload.least_s(seconds_per_term))
    print(f"designing for {selection.describe()} ({len(selection.points_m)} points); estimated at least {least}, at "
          f"most the {describe_duration(settings.budget_s)} budget, on {workload.workers} worker(s), "
          f"{workload.memory_bytes / 1e6:,.0f} MB; Ctrl-C stops it", file=sys.stderr)
    started = time.perf_counter()
    result = optimize_placement(environment, selection, settings, progress=_print_progress)
    elapsed_s = time.perf_counter() - started
    _print_outcome(result)
    ids = tuple(range(len(result.positions_m)))
    constellation = AnchorConstellation(environment.frame_id, ids, result.positions_m, str(arguments.output))
    verdict = "meets" if result.target_met else "cannot meet (infeasible with these limits)"
    write_text_atomically(arguments.output, anchors_yaml(
        constellation, f"placement optimize: {environment.name}, {len(ids)} anchors, {arguments.pairs} pairs\n"
                       f"mean bound {result.objective_m:.4f} m over '{selection.describe()}', {verdict} the "
                       f"{arguments.target} m target"))
    pairs = np.array(result.pairs)
    heatmap = compute_heatmap(environment, result.positions_m, pairs, arguments.sigma, arguments.height,
                              arguments.resolution, arguments.region)
    if arguments.png:
        with written_atomically(arguments.png) as png:
            render_heatmap_png(heatmap, environment, result.positions_m, ids, pairs, png)
    heatmap_section = _heatmap_section(heatmap, arguments.region)
    return {
        "command": "optimize", "environment": environment.name, "sigma_m": arguments.sigma, "seed": arguments.seed,
        "target_rmse_m": arguments.target, "target_met": result.target_met, "mean_rmse_m": result.objective_m,
        "pairs_needed": len(result.pairs) if result.target_met else None,
        "baseline_corners_midpoints_rmse_m": result.baseline_objective_m,
        "improvement_vs_baseline_percent": 100.0 * (1.0 - result.objective_m / result.baseline_objective_m),
        "floor_rmse_m": result.floor_m,
        "anchors": [{"id": k, "position": np.round(p, 4).tolist()} for k, p in zip(ids, result.positions_m,
                                                                                       strict=True)],
        "pairs": [list(pair) for pair in result.pairs], "pair_kind": arguments.pairs,
        "bound_vs_pairs": [{"anchors": step.anchors, "pairs": step.pairs, "mean_rmse_m": step.objective_m,
                            "baseline_rmse_m": step.baseline_objective_m, "target_met": step.target_met,
                            "set_mean_rmse_m": list(step.set_means_m), "searches": asdict(step.spread)}
                           for step in result.history],
        "restarts": settings.restarts, "budget_s": settings.budget_s, "budget_exhausted": result.budget_exhausted,
        "workers": result.workers, "mounting_candidates": result.candidates, "optimization_time_s": elapsed_s,
        "unobservable_cells": heatmap_section["unobservable_cells"], "heatmap": heatmap_section,
        "samples": _samples_section(selection, result.bound),
    }


def _print_progress(progress: OptimizerProgress) -> None:
    if progress.event == "count":
        print(progress.describe(), file=sys.stderr)


def _print_outcome(result: PlacementResult) -> None:
    """Per count, what its searches found; each sample set's bound; the floor; the budget."""
    for step in result.history:
        verdict = "meets" if step.target_met else "misses"
        print(f"{step.anchors} anchors: best {step.objective_m:.4f} m ({verdict} the target); "
              f"{step.spread.describe()}", file=sys.stderr)
    if len(result.selection.names) > 1:
        sets = ", ".join(f"{name} {mean_m:.3f} m" for name, mean_m in zip(result.selection.names, result.set_means_m,
                                                                          strict=True))
        print(f"mean bound per sample set: {sets}", file=sys.stderr)
    print(f"no layout of {len(result.pairs)} pairs can go below {result.floor_m:.4f} m here (the floor)",
          file=sys.stderr)
    if result.budget_exhausted:
        print("the budget ended the search: a larger --budget-s may find a better layout or fewer anchors",
              file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    arguments = build_parser().parse_args(argv)
    # ValueError: ConfigurationError, PairSpecError and numeric refusals.
    return run_command(f"placement {arguments.command}", lambda: _run(arguments), usage_errors=(ValueError,))


def _run(arguments: argparse.Namespace) -> int:
    # Every output is checked before the work and written whole (or not at all).
    for what, path in _outputs(arguments):
        check_writable(path, what)
    report = _evaluate(arguments) if arguments.command == "evaluate" else _optimize(arguments)
    write_text_atomically(arguments.report, json.dumps(report, indent=2) + "\n")
    mean = report["mean_rmse_m"]
    verdict = "no point is observable with these pairs" if mean is None else f"mean bound {mean:.4f} m"
    print(f"{verdict}; report written to {arguments.report}")
    return 0


def _outputs(arguments: argparse.Namespace) -> list[tuple[str, pathlib.Path]]:
    outputs = [("report", arguments.report)]
    if arguments.png is not None:
        outputs.append(("--png", arguments.png))
    if arguments.command == "optimize":
        outputs.append(("--output", arguments.output))
    return outputs


if __name__ == "__main__":
    raise SystemExit(main())
