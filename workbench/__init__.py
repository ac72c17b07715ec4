"""Solar workbench: learning-based, fault-tolerant control of the ACUREX solar field.

Reproduces and extends Cardoso et al., "Experiments with a fault tolerant adaptive
controller on a solar power plant" (ACUREX field, Plataforma Solar de Almería).

The objects a Python user starts from are importable from here; ``docs/architecture.md``
draws the layers they come from.

Examples
--------
>>> import workbench
>>> from dataclasses import replace
>>> scenario = replace(workbench.get_scenario("paper-5.1"), end="12:05")
>>> workbench.run_experiment(scenario, "pi-ff").metrics["n_samples"]
20
"""

from workbench._version import __version__
from workbench.control.exact_model_bound import ExactModelBound
from workbench.control.nmpc import NeuralMPC, NeuralMPCConfig
from workbench.control.registry import CONTROLLER_NAMES, make_controller
from workbench.datasets.faultset import load_faultset, make_faultset
from workbench.diagnosis.classifier_training import train_classifier
from workbench.diagnosis.classifiers import load_classifier
from workbench.diagnosis.supervisor import Supervisor
from workbench.errors import ConfigError, DataError, DivergenceError, WorkbenchError
from workbench.estimation.dual_ukf import DualUKF, DualUKFConfig
from workbench.experiments.closed_loop import build_controller, run_experiment
from workbench.loop import ControlAction, Observation
from workbench.model.checkpoint import Checkpoint, load_checkpoint, save_checkpoint
from workbench.model.data import load_segments
from workbench.model.nssnn import NSSNN, NSSNNConfig
from workbench.model.train import TrainConfig, train
from workbench.physics.field import NOMINAL_FIELD, FieldParameters
from workbench.sim.field import AcurexField
from workbench.sim.runner import RunResult, run_batch, run_scenario
from workbench.sim.scenarios import SCENARIOS, Scenario, get_scenario

__all__ = [
    "__version__", "WorkbenchError", "ConfigError", "DataError", "DivergenceError",
    "FieldParameters", "NOMINAL_FIELD", "AcurexField", "Scenario", "SCENARIOS", "get_scenario",
    "RunResult", "run_scenario", "run_batch", "run_experiment", "build_controller",
    "Observation", "ControlAction", "CONTROLLER_NAMES", "make_controller", "NeuralMPC", "NeuralMPCConfig",
    "ExactModelBound", "NSSNN", "NSSNNConfig", "TrainConfig", "train", "load_segments", "Checkpoint",
    "load_checkpoint", "save_checkpoint", "DualUKF", "DualUKFConfig", "Supervisor", "train_classifier",
    "load_classifier", "make_faultset", "load_faultset",
]
