"""``twin sweep``: a scenario over the cartesian product of key values, one CSV.

    twin sweep default --grid sensor.delay_ms=0,100,200 --grid controller.kind=smith,modified-smith

:mod:`.grid` parses ``--grid`` and builds and checks every case before any runs;
:mod:`.runner` runs a list of cases on the task engine (:mod:`twin.analyses.engine`:
this process, local Dask workers, or a Dask cluster with ``--scheduler``) into one CSV,
streamed as cases finish and resumable (``--resume DIR``); :mod:`.command` is the command
line.  The CSV has one row per case: ``case``, the grid keys, then the main metrics with
the vision block flattened (``vision_frames``, ...).  Wall-clock columns are left out:
the file of a given grid is the same byte for byte whatever the engine and the number of
workers.

A caller may pass its own ``case_fn(scenario) -> dict`` (a top-level, picklable function)
to :func:`run_sweep` to compute other columns per case (the analyses do).
"""

from .command import add_arguments, format_summary, output_folder, run_command
from .grid import SweepCase, aliasing_warning, build_cases, case_where, parse_grid, precheck, split_values
from .runner import METRIC_COLUMNS, SweepResult, begin_record, metrics_row, plan_fingerprint, run_sweep, write_record

__all__ = ["METRIC_COLUMNS", "split_values", "parse_grid", "SweepCase", "build_cases", "precheck",
           "aliasing_warning", "case_where", "metrics_row", "run_sweep", "SweepResult", "format_summary",
           "output_folder", "plan_fingerprint", "begin_record", "write_record", "add_arguments", "run_command"]
