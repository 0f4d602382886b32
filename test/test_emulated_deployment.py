"""The emulated handheld deployment: design → deploy → evaluate, through real processes over DDS.

`placement optimize` designs the cafeteria/hallway layout for the 20 cm target; a handheld
walks the environment's route in real time (its LPS sniffer on a pty hearing the designed
anchors in TDoA3 over the environment's NLOS model, its IMU on agent_0/imu) into
lps_driver_node and eskf_node (config/eskf.yaml as shipped). The live estimate must stay
within twice the design's bound along the route (the paper measured 28 cm against 17 cm).
"""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

from uwb_common.processes import executable_path
from uwb_evaluation.core.routes import route_names
from uwb_evaluation.emulated_deployment import Design, run_emulated_deployment
from uwb_placement.core.environment import load_environment

ENVIRONMENT = "cafeteria_hallway"
IMU_RATE_HZ = 420.0
AGENTS_IMU_RATE_HZ = 200.0
# A filter that lost its track drifts metres off within seconds; the forecasts of one whose TDOA
# come 1.5 s late are off by up to 2 m at walking speed (seen: RMSE 1.6-1.8 m, 2026-12-21).
LOST_TRACK_M = 3.0


def params_files(config_dir) -> dict:
    """The nodes' params files as shipped."""
    return {"eskf_params": config_dir / "eskf.yaml", "driver_params": config_dir / "lps_driver.yaml"}


def make_design(directory, config_dir, *arguments) -> Design:
    anchors_file, report_file = directory / "design.yaml", directory / "design.json"
    subprocess.run([str(executable_path("uwb_placement", "placement")), "optimize", "--environment",
                    str(config_dir / "environments" / f"{ENVIRONMENT}.yaml"), "--target", "0.20", "--seed", "0",
                    *arguments, "--output", str(anchors_file), "--report", str(report_file)],
                   check=True, capture_output=True, timeout=120)
    return Design.load(anchors_file, report_file)


@pytest.fixture
def design(tmp_path, config_dir) -> Design:
    """The layout for the route the handheld walks."""
    return make_design(tmp_path, config_dir, "--max-anchors", "16")


@pytest.fixture
def fleet_design(tmp_path, config_dir) -> Design:
    """The best 10-anchor layout for all five routes: every route covered, and the sniffers'
    TDoA3 traffic of 10 anchors, which five agents' drivers and filters keep up with on 2 cores
    (the 16 anchors that bring every route to 20 cm do not, yet: see the README)."""
    return make_design(tmp_path, config_dir, "--samples", "all_routes", "--max-anchors", "10", "--restarts", "3")


def test_live_rmse_along_the_walked_route_is_within_twice_the_designs_bound(tmp_path, config_dir, launch_node,
                                                                           design):
    result = run_emulated_deployment(config_dir / "environments" / f"{ENVIRONMENT}.yaml", design, ["trajectory"],
                                     tmp_path, launch_node, **params_files(config_dir), imu_rate_hz=IMU_RATE_HZ)
    judgement = result.agents[0].judgement
    summary = judgement.summary()
    walk_s = summary["span_s"][1] - summary["span_s"][0]
    print(f"\n{len(design.anchors.ids)} anchors, pairs {design.pairs}: RMSE {summary['rmse_m']:.3f} m, "
          f"bound RMS {summary['bound_rms_m']:.3f} m (mean {summary['bound_mean_m']:.3f} m), ratio "
          f"{summary['rmse_to_bound_ratio']:.2f}; p95 {summary['p95_error_m']:.3f} m, "
          f"max {summary['max_error_m']:.3f} m; "
          f"TDOA residual robust std {summary['tdoa_residual_robust_std_m']:.3f} m "
          f"over {judgement.tdoa_residual_m.size} TDOA; "
          f"CPU share {', '.join(f'{name} {share:.2f}' for name, share in result.cpu_share.items())}")
    for time_s, bound_m, error_m in zip(judgement.bound_time_s[::10], judgement.bound_m[::10],
                                        judgement.error_at_bound_m[::10], strict=True):
        print(f"  {time_s - summary['span_s'][0]:5.1f} s: bound {bound_m:.3f} m, error {error_m:.3f} m")
    assert walk_s > 15.0  # 21 m at 1.2 m/s
    assert summary["n_estimates_scored"] > 0.8 * IMU_RATE_HZ * walk_s  # the filter tracked the whole walk
    assert summary["bound_unobservable_points"] == 0
    assert summary["rmse_m"] <= 2.0 * summary["bound_rms_m"]


@pytest.mark.timeout(300)  # 60 s here, over 120 on the CI machine (pytest-timeout fired there, unheard, in gc)
@pytest.mark.parametrize("busy", [0, 3], ids=["quiet", "three_busy_processes"])
def test_five_agents_at_once_are_each_tracked_in_their_own_namespace(tmp_path, config_dir, launch_node,
                                                                    fleet_design, busy_processes, busy):
    """The paper's multi-agent experiment: five handhelds on the environment's five routes, one
    driver and one ESKF per namespace, at 200 Hz IMU (five at 420 Hz would need 2.4 cores here).
    Also with three processes keeping the cores busy: an agent the machine cannot keep up with
    is thinned and says so, and is still tracked; when the emulator itself cannot keep its
    schedule, every agent's line says so and none is judged."""
    busy_processes(busy)
    environment_file = config_dir / "environments" / f"{ENVIRONMENT}.yaml"
    routes = route_names(load_environment(environment_file))
    assert len(routes) == 5
    result = run_emulated_deployment(environment_file, fleet_design, routes, tmp_path, launch_node,
                                     **params_files(config_dir), imu_rate_hz=AGENTS_IMU_RATE_HZ)
    assert [agent.namespace for agent in result.agents] == [f"agent_{index}" for index in range(5)]
    assert [agent.route for agent in result.agents] == routes
    for agent in result.agents:
        summary = agent.judgement.summary()
        walk_s = summary["span_s"][1] - summary["span_s"][0]
        rmse = "no estimate" if summary["rmse_m"] is None else f"RMSE {summary['rmse_m']:.3f} m"
        print(f"{agent.namespace} {agent.route}: {rmse}, bound RMS {summary['bound_rms_m']:.3f} m, "
              f"{summary['n_estimates_scored']} estimates over {walk_s:.1f} s; the machine {agent.machine_line()}")
    emulator = result.agents[0].emulator
    if emulator.behind:
        # The emulator itself could not keep its schedule (it stamps the IMU with it, and drops
        # what is too late): every graph was fed late or lost samples, and nothing here measures
        # the system. What is asserted is that it says so.
        said = emulator.describe()
        assert all(agent.behind_real_time and said in agent.machine_line() for agent in result.agents)
        print(f"{said}: the agents are not judged")
        return
    kept_up = [agent for agent in result.agents if not agent.behind_real_time]
    for agent in result.agents:
        summary = agent.judgement.summary()
        walk_s = summary["span_s"][1] - summary["span_s"][0]
        assert agent.output_lag is not None, agent.route  # every agent is tracked, behind real time or not
        if agent.behind_real_time:  # thinned odometry and forecasts, said so: it must still be tracking
            assert summary["rmse_m"] < LOST_TRACK_M, agent.route
            continue
        # Where the start is poorly covered the filter starts late: 19-52% of the walk seen here
        # on a layout for one route.
        assert summary["n_estimates_scored"] > 0.1 * AGENTS_IMU_RATE_HZ * walk_s, agent.route
        assert summary["rmse_m"] < 4.0 * max(summary["bound_rms_m"], 0.2), agent.route
    # The routes the layout was designed for, together, stay within 3× their bound where the
    # machine kept up. Each route walked alone on this design, quiet, with its noise draw
    # (2026-12-21): 1.15-1.82× on three routes, 2.06× on cafeteria_west (0.437 m against
    # 0.212 m), 2.35× on the trajectory (0.902 m against 0.385 m; 0.75 m in an earlier run).
    # In a fleet on the CI machine, cafeteria_west alone kept up, at 2.55×.
    summaries = [agent.judgement.summary() for agent in kept_up]
    if summaries:
        mean_rmse_m = np.mean([summary["rmse_m"] for summary in summaries])
        assert mean_rmse_m <= 3.0 * np.mean([summary["bound_rms_m"] for summary in summaries])
