"""The MuJoCo XY table: the MJCF build, the drives and their friction, the as-built errors.

- :mod:`~twin.machine.table`     :class:`XYTable`: physics, machine errors, encoders, truth
- :mod:`~twin.machine.drive`     motor + leadscrew parameters, lubrication, friction shape
- :mod:`~twin.machine.as_built`  squareness, lead, straightness and thermal errors as geometry

Imports only the shared leaves (:mod:`twin.scenario`).
"""

from .drive import FRICTION_PRESETS, DriveParameters
from .table import AXES, MODEL_PATH, XYTable

__all__ = ["XYTable", "DriveParameters", "FRICTION_PRESETS", "MODEL_PATH", "AXES"]
