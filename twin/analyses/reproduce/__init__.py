"""``twin reproduce``: the dissertation's simulation tables re-run on the transfer-function plant.

Tables 5-1, 5-2, 5-3 (Smith predictor under delay, interval, both), 6-1, 6-5 (path
prediction by extrapolation), 6-9 (model input corrector), 6-11, 6-13 (both combined)
are re-run with ``plant.kind = "transfer-function"`` (Eq. 5.2 as the plant, Eq. 5.3 as
the model), ``sensor.kind = "emulated"``, the dissertation's PI (Kc = 10 V/mm,
Ti = 0.05 s) and its 0.2 Hz, 2 mm p-p sine on X, and printed beside the published
numbers (``published_tables.csv``, simulation rows, embedded below).

Method names of the tables map onto one mechanism (:class:`~twin.control.smith.SmithPredictor`):

=============  ====================================================================
``smith_zoh``  ``controller.kind = "smith"`` (held residual)
``zoh`` ...    ``controller.kind = "modified-smith"``, ``path_prediction = zoh/foh/soh/toh``,
               ``corrector_gain = 0``
``zoh_m`` ...  the same with the model input corrector, ``corrector_gain = CORRECTOR_GAIN_V_PER_MM``
interval 0     continuous feedback (a sample every cycle)
=============  ====================================================================

**Where the noise goes.**  The dissertation says its simulations have "Gaussian noise"
but not where.  Its own numbers locate it *outside* the feedback path: Table 6-1 has the
cubic extrapolation (TOH) at a 100-cycle interval at 4.63 um, *below* the continuous case
(4.67 um).  A cubic extrapolation multiplies sample noise by up to sqrt(69) ~ 8, so any
noise on the vision samples shows at once (here 1 um of sensor noise turns TOH at 50
cycles from 1.6 um into 12 um).  So by default (``noise = "recording"``) the vision
samples are clean (``sensor.noise_um = 0``) and Gaussian noise of ``RECORDING_NOISE_UM``
per axis is added to the recorded plant output the RMS is computed from, sized so that
the continuous case lands at ~5 um, in the dissertation's 4.67-6.42 um.  With
``noise = "sensor"`` the same-sized floor comes instead from the emulated sensor's noise
(``SENSOR_NOISE_UM``), in the loop: the honest camera-like case, which the dissertation's
numbers do not follow (see :func:`reproduce`'s ``noise``).

**Corrector gain.**  The dissertation gives no value for Kp2: "tuned heuristically so
that the model output maintain as close as the plant output" (p.100); Appendix B bounds
it below 10.775 for the undelayed continuous loop.  Delay lowers that bound a lot (the
held residual keeps pushing the model for the whole delay): here 2 V/mm diverges at
200 ms | 100 cycles.  ``CORRECTOR_GAIN_V_PER_MM = 1.0`` lowers the error in every case of
Table 6-9 and keeps a margin of 2 to that divergence.

Examples
--------
>>> sorted(SIM_TABLES)
['5-1', '5-2', '5-3', '6-1', '6-11', '6-13', '6-5', '6-9']
>>> method_overrides("soh_m")
{'kind': 'modified-smith', 'path_prediction': 'soh', 'corrector_gain': 1.0}
"""

from .cases import (
    CORRECTOR_GAIN_V_PER_MM,
    DEFAULT_DURATION_S,
    RECORDING_NOISE_UM,
    SENSOR_NOISE_UM,
    ReproduceResult,
    case_scenario,
    method_overrides,
    reproduce,
    run_case,
)
from .command import add_arguments, cli_main, run_command
from .published import SIM_TABLES, TABLE_TITLES, TOLERANCE, published_rows
from .report import format_report, format_table, write_outputs
from .trends import check_trends

__all__ = [
    "SIM_TABLES",
    "CORRECTOR_GAIN_V_PER_MM",
    "RECORDING_NOISE_UM",
    "SENSOR_NOISE_UM",
    "published_rows",
    "method_overrides",
    "case_scenario",
    "run_case",
    "reproduce",
    "ReproduceResult",
    "format_table",
    "cli_main",
    "check_trends",
    "format_report",
    "write_outputs",
    "add_arguments",
    "run_command",
    "TOLERANCE",
    "DEFAULT_DURATION_S",
    "TABLE_TITLES",
]
