"""The paper's experiment: an experiment file, the teach-and-repeat protocol."""

from lookaround.experiment.config import (
    ExperimentConfig,
    Grid,
    RealDataset,
    RepresentationSpec,
    SearchOptions,
    SimulatedDataset,
    Split,
    load_experiment,
    parse_experiment,
)

__all__ = [
    "ExperimentConfig",
    "Grid",
    "RealDataset",
    "RepresentationSpec",
    "SearchOptions",
    "SimulatedDataset",
    "Split",
    "load_experiment",
    "parse_experiment",
]
