"""The paper's experiment: an experiment file, the teach-and-repeat protocol, the runner."""

from lookaround.experiment.config import (
    ExperimentConfig,
    Grid,
    RealDataset,
    ReportConfig,
    RepresentationSpec,
    SimulatedDataset,
    Split,
    load_experiment,
    parse_experiment,
)
from lookaround.experiment.runner import PairResult, Results, run_experiment

__all__ = [
    "ExperimentConfig",
    "Grid",
    "PairResult",
    "RealDataset",
    "ReportConfig",
    "RepresentationSpec",
    "Results",
    "SimulatedDataset",
    "Split",
    "load_experiment",
    "parse_experiment",
    "run_experiment",
]
