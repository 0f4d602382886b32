"""uwb-evaluate: real bags → the report, on a local process pool and on a Dask cluster with the
same figures; a failing bag fails alone; user mistakes and an absent cluster in one line."""

import json
import signal
import socket
import subprocess
import sys
import time

import psutil
import pytest

from uwb_common.processes import executable_path

FLIGHTS = ("0426-traj1", "0426-traj5")  # among the shortest (56 and 57 s): one TDoA2, one TDoA3


def run_evaluate(*arguments, timeout_s=120):
    return subprocess.run([str(executable_path("uwb_evaluation", "uwb-evaluate")), *map(str, arguments)],
                          capture_output=True, text=True, timeout=timeout_s)


def util_arguments(util_data_dir, output_dir, *bags):
    bags = bags or [util_data_dir / f"{flight}.bag" for flight in FLIGHTS]
    return (*bags, "--anchors", util_data_dir / "anchors_0426.yaml", "--profile", "util", "--output-dir", output_dir)


def read_runs(output_dir):
    return {run["name"]: run for run in json.loads((output_dir / "report.json").read_text())["runs"]}


@pytest.fixture(scope="module")
def pool_run(tmp_path_factory, util_data_dir):
    output_dir = tmp_path_factory.mktemp("pool")
    result = run_evaluate(*util_arguments(util_data_dir, output_dir), "--jobs", "2")
    return result, output_dir


@pytest.fixture(scope="module")
def dask_run(tmp_path_factory, util_data_dir):
    """The same bags and a file that is no bag, on a two-worker cluster (processes) on loopback."""
    distributed = pytest.importorskip("distributed")
    output_dir = tmp_path_factory.mktemp("dask")
    broken = output_dir.parent / "broken.bag"
    broken.write_text("not a bag\n")
    bags = [util_data_dir / f"{flight}.bag" for flight in FLIGHTS] + [broken]
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None,
                                  host="127.0.0.1") as cluster:
        result = run_evaluate(*util_arguments(util_data_dir, output_dir, *bags), "--dask", cluster.scheduler_address)
    return result, output_dir


def test_two_bags_on_a_local_pool_give_the_report_and_a_line_each(pool_run):
    result, output_dir = pool_run
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    for flight in FLIGHTS:
        assert sum(f"] {flight}: RMSE 0." in line for line in lines) == 1, result.stdout
    assert f"report: {output_dir / 'index.html'}" in lines
    runs = read_runs(output_dir)
    assert sorted(runs) == sorted(FLIGHTS)
    for run in runs.values():
        # Real data (NLOS, biases) stays above the LOS bound of the pairs the flight measured.
        assert 0 < run["bound_rms_m"] < run["rmse_m"] < 1.0
        assert run["rmse_to_bound_ratio"] == pytest.approx(run["rmse_m"] / run["bound_rms_m"])
        assert run["bound_label"] == "LOS bound of the measured pairs" and run["bound_unobservable_points"] == 0
    assert len(runs["0426-traj1"]["bound_pairs"]) == 8  # TDoA2: the ring
    assert len(runs["0426-traj5"]["bound_pairs"]) > 8  # TDoA3: many pairs


def test_a_dask_cluster_gives_the_figures_of_the_local_pool(pool_run, dask_run):
    (_, pool_dir), (_, dask_dir) = pool_run, dask_run
    assert read_runs(dask_dir) == read_runs(pool_dir)


def test_a_bag_that_fails_on_the_cluster_fails_alone(dask_run):
    result, output_dir = dask_run
    assert result.returncode == 1
    failure = [line for line in result.stdout.splitlines() if "broken failed:" in line]
    assert len(failure) == 1 and "Traceback" not in result.stdout + result.stderr
    assert sorted(read_runs(output_dir)) == sorted(FLIGHTS)
    assert "broken failed" in json.loads((output_dir / "report.json").read_text())["notes"]


@pytest.mark.parametrize("missing", ["bag", "anchors"])
def test_a_missing_input_is_named_in_one_line(tmp_path, util_data_dir, missing):
    bag, anchors = util_data_dir / "0426-traj1.bag", util_data_dir / "anchors_0426.yaml"
    absent = tmp_path / "absent.yaml"
    result = run_evaluate(absent if missing == "bag" else bag, "--anchors", absent if missing == "anchors" else anchors,
                          "--profile", "util", "--output-dir", tmp_path / "out")
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1 and str(absent) in result.stderr
    assert not (tmp_path / "out" / "report.json").exists()


def test_an_unknown_parameter_to_set_is_named_in_one_line(tmp_path, util_data_dir):
    result = run_evaluate(*util_arguments(util_data_dir, tmp_path / "out"), "--set", "no_such_parameter=1")
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1 and "no_such_parameter" in result.stderr


def free_loopback_port():
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_an_unreachable_dask_scheduler_fails_in_one_line_within_seconds(tmp_path, util_data_dir):
    address = f"tcp://127.0.0.1:{free_loopback_port()}"
    started_s = time.monotonic()
    result = run_evaluate(*util_arguments(util_data_dir, tmp_path / "out"), "--dask", address, timeout_s=30)
    assert time.monotonic() - started_s < 10
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1 and address in result.stderr


def test_without_distributed_dask_says_how_to_install_it(tmp_path, util_data_dir):
    arguments = [str(a) for a in util_arguments(util_data_dir, tmp_path / "out")] + ["--dask", "tcp://127.0.0.1:1"]
    hide_distributed = ("import sys; sys.modules['distributed'] = None; from uwb_evaluation.evaluate_cli import main; "
                        f"sys.exit(main({arguments!r}))")
    result = subprocess.run([sys.executable, "-c", hide_distributed], capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert result.stderr.strip() == "uwb-evaluate: --dask needs the distributed package: pip install distributed"


def ended(process):
    """Gone, or a zombie (ended, with no parent left to reap it)."""
    try:
        return process.status() == psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return True


def test_sigterm_stops_it_and_its_workers_within_2_s(tmp_path, util_data_dir):
    process = subprocess.Popen([str(executable_path("uwb_evaluation", "uwb-evaluate")),
                                *map(str, util_arguments(util_data_dir, tmp_path / "out")), "--jobs", "2"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline_s = time.monotonic() + 30
        workers = []
        while len(workers) < 2 and time.monotonic() < deadline_s:  # forked by the pool's fork server
            descendants = psutil.Process(process.pid).children(recursive=True)
            workers = [child for child in descendants if child.ppid() != process.pid]
            time.sleep(0.1)
        assert len(workers) == 2
        time.sleep(0.5)  # inside the replays
        process.send_signal(signal.SIGTERM)
        started_s = time.monotonic()
        _, stderr = process.communicate(timeout=10)
        assert time.monotonic() - started_s < 2.0
        assert process.returncode == 130 and "interrupted" in stderr
        _, alive = psutil.wait_procs(descendants, timeout=1.0)  # the workers, the fork server, the tracker
        assert all(map(ended, alive))
        assert not (tmp_path / "out" / "report.json").exists()
    finally:
        process.kill()
        process.wait()


def test_span_whole_scores_all_of_the_truth(tmp_path, util_data_dir, pool_run):
    """A ground robot's run never leaves the ground: --span whole scores it from the first estimate,
    take-off and landing included (here: more estimates than the motion span of the same flight)."""
    _, pool_dir = pool_run
    bag = util_data_dir / f"{FLIGHTS[1]}.bag"
    result = run_evaluate(*util_arguments(util_data_dir, tmp_path / "whole", bag), "--span", "whole", "--jobs", "1")
    assert result.returncode == 0, result.stderr
    whole, motion = read_runs(tmp_path / "whole")[FLIGHTS[1]], read_runs(pool_dir)[FLIGHTS[1]]
    assert whole["span_s"][0] < motion["span_s"][0] and whole["span_s"][1] > motion["span_s"][1]
    assert whole["n_estimates_scored"] > motion["n_estimates_scored"]


def test_an_output_directory_holding_other_files_is_refused_before_the_work(tmp_path, util_data_dir):
    output_dir = tmp_path / "busy"
    output_dir.mkdir()
    (output_dir / "notes.txt").write_text("mine\n")
    result = run_evaluate(*util_arguments(util_data_dir, output_dir))
    assert result.returncode == 2 and "holds other files (notes.txt)" in result.stderr
    assert result.stdout == ""  # refused before any bag was replayed (each prints its line)
    assert sorted(path.name for path in output_dir.iterdir()) == ["notes.txt"]
