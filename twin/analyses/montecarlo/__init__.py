"""``twin montecarlo``: a tolerance study over machines drawn from distributions.

    twin montecarlo as-built --samples 200 --set sensor.kind=emulated \\
        --vary machine.squareness_urad=normal(0,300) --vary machine.backlash_um=uniform(5,40) \\
        --vary sensor.delay_ms=uniform(50,300) --controllers encoder-pi,smith+corrector

:mod:`.distributions` parses ``--vary`` and draws (seeded, one stream per key);
:mod:`.study` builds the cases (every set-up, named as in ``twin compare``, on every
machine) and the statistics; :mod:`.sensitivity` says which key drives each set-up's
error; :mod:`.report` is the table and the plot; :mod:`.command` the command line.  The
cases run on the task engine like a sweep's (:func:`twin.analyses.sweep.run_sweep`):
locally or on a Dask cluster, streamed into ``DIR/montecarlo.csv``, resumable with
``--resume DIR``, the same bytes on any engine.  ``DIR/montecarlo.json`` holds the plan
and the summary, ``DIR/montecarlo.png`` the CDFs and each set-up's error against its
driving key.
"""

from .command import add_arguments, run_command
from .distributions import Distribution, draw, parse_vary, parse_varies
from .sensitivity import drivers, sensitivity
from .study import DEFAULT_SETUPS, build_study, read_rows, summarize

__all__ = ["add_arguments", "run_command", "Distribution", "draw", "parse_vary", "parse_varies", "drivers",
           "sensitivity", "DEFAULT_SETUPS", "build_study", "read_rows", "summarize"]
