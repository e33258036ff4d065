"""The paper's studies with learned policies: ``ec2c-gym reproduce`` (needs ``ec2c-gym[lerobot]``).

* :mod:`.cells`: demonstrations, policies and trials, each done once and cached by its settings;
* :mod:`.tables`: the paper's tables as data (which trial fills each cell, the paper's numbers);
* :mod:`.sweeps`: one parameter swept past the paper per study, plotted;
* :mod:`.reproduce`: runs a table and prints ours beside the paper's.
"""

from ec2c_gym.studies.cells import Cache, Demos, Policy, Trial
from ec2c_gym.studies.reproduce import STUDIES, ReproduceError, Result, reproduce
from ec2c_gym.studies.sweeps import SWEEPS
from ec2c_gym.studies.tables import TABLES, Budget, Cell, Row, Table

__all__ = [
    "STUDIES",
    "SWEEPS",
    "TABLES",
    "Budget",
    "Cache",
    "Cell",
    "Demos",
    "Policy",
    "ReproduceError",
    "Result",
    "Row",
    "Table",
    "Trial",
    "reproduce",
]
