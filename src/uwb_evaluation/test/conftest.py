"""Real UTIL flights, replayed offline and judged once per test session, and a report of them."""

from __future__ import annotations

import pathlib

import pytest

from uwb_bag.reader import UTIL_LAYOUT
from uwb_common.core.anchors import load_anchors
from uwb_eskf.node_settings import DEFAULT_PUBLISH_RATE_HZ
from uwb_eskf.offline import load_config
from uwb_evaluation.core.judgement import RunJudgement
from uwb_evaluation.core.report import Layout, write_report
from uwb_evaluation.evaluate_cli import EvaluationSetup, evaluate_bag
from uwb_placement.core.environment import load_environment

# Two of the shorter flights, of the two TDOA modes (0426-traj5: TDoA3, 0426-traj2: TDoA2's ring).
FLIGHT_GROUPS = {"0426-traj5": "UTIL offline replay", "0426-traj2": "UTIL, second group"}


@pytest.fixture(scope="session")
def util_judgements(util_data_dir, config_dir) -> list[RunJudgement]:
    """As `uwb-evaluate` judges a flight: the motion span; the bound in the arena for the pairs it measured, at the
    filter's σ."""
    anchors = load_anchors(util_data_dir / "anchors_0426.yaml")
    config = load_config(config_dir / "eskf.yaml")
    environment = load_environment(config_dir / "environments" / "util_arena.yaml")
    return [evaluate_bag(util_data_dir / f"{name}.bag",
                         EvaluationSetup(anchors, config, UTIL_LAYOUT, environment, config.tdoa_std_m,
                                         "LOS bound of the measured pairs", group, DEFAULT_PUBLISH_RATE_HZ))
            for name, group in FLIGHT_GROUPS.items()]


@pytest.fixture(scope="session")
def util_layout(util_judgements) -> Layout:
    bound = util_judgements[0].bound
    return Layout("UTIL 0426, TDoA3 pairs", bound.environment, bound.anchors, bound.pairs, bound.sigma_m)


@pytest.fixture(scope="session")
def util_report(tmp_path_factory, util_judgements, util_layout) -> pathlib.Path:
    """index.html of a report of both flights and the arena's layout."""
    return write_report(tmp_path_factory.mktemp("report") / "report", util_judgements, [util_layout],
                        notes={"data": "UTIL 0426 flights replayed offline through the ESKF"})
