"""Demonstration data: object-centric states, ground controllers, trajectories, datasets on disk.

Importing this package needs only numpy (no torch, no pymunk).
"""

from .controllers import ControllerSpec, ParamSpace
from .dataset import (
    FORMAT_NAME,
    FORMAT_VERSION,
    Dataset,
    DatasetFormatError,
    load_dataset,
    merge_datasets,
    save_dataset,
)
from .given import DemoSource, GivenClassifier, GivenDomain, Simulator
from .state import Action, GoalAtom, GroundController, State, Trajectory
from .validate import DatasetCheck, DatasetProblem, DatasetValidationError, dataset_hash, validate_dataset

__all__ = [
    "FORMAT_NAME", "FORMAT_VERSION", "Action", "ControllerSpec", "Dataset", "DatasetCheck", "DatasetFormatError",
    "DatasetProblem", "DatasetValidationError", "DemoSource", "GivenClassifier", "GivenDomain", "GoalAtom",
    "GroundController", "ParamSpace", "Simulator", "State", "Trajectory", "dataset_hash", "load_dataset",
    "merge_datasets", "save_dataset", "validate_dataset",
]
