"""The dissertation's simulation tables as published (``published_tables.csv``, simulation rows) and the tolerance held against them."""

from __future__ import annotations

import csv
import io

__all__ = ["SIM_TABLES", "TABLE_TITLES", "TOLERANCE", "published_rows"]


SIM_TABLES = ("5-1", "5-2", "5-3", "6-1", "6-5", "6-9", "6-11", "6-13")


TABLE_TITLES = {
    "5-1": "Smith predictor, delayed feedback",
    "5-2": "Smith predictor, intermittent feedback",
    "5-3": "Smith predictor, delayed and intermittent feedback",
    "6-1": "extrapolation, intermittent feedback",
    "6-5": "extrapolation, delayed and intermittent feedback",
    "6-9": "model input corrector",
    "6-11": "extrapolation + corrector, intermittent feedback",
    "6-13": "extrapolation + corrector, delayed and intermittent feedback",
}


TOLERANCE = 0.40


# the simulation rows of ../shared/spec/published_tables.csv (Wong 2011)
_PUBLISHED = """table,delay_ms,interval_cycles,method,rms_um
5-1,0,0,smith_zoh,5.27
5-1,100,0,smith_zoh,11.89
5-1,200,0,smith_zoh,18.47
5-1,300,0,smith_zoh,24.96
5-1,400,0,smith_zoh,31.29
5-1,500,0,smith_zoh,37.44
5-2,0,0,smith_zoh,6.42
5-2,0,50,smith_zoh,6.95
5-2,0,100,smith_zoh,10.39
5-2,0,150,smith_zoh,18.14
5-2,0,200,smith_zoh,22.20
5-2,0,250,smith_zoh,27.05
5-3,0,0,smith_zoh,5.27
5-3,100,50,smith_zoh,15.13
5-3,200,100,smith_zoh,26.39
5-3,300,150,smith_zoh,35.65
5-3,400,200,smith_zoh,44.90
5-3,500,250,smith_zoh,53.40
6-1,0,0,zoh,4.67
6-1,0,0,foh,4.67
6-1,0,0,soh,4.67
6-1,0,0,toh,4.67
6-1,0,50,zoh,7.47
6-1,0,50,foh,5.02
6-1,0,50,soh,4.75
6-1,0,50,toh,4.73
6-1,0,100,zoh,13.74
6-1,0,100,foh,6.35
6-1,0,100,soh,4.64
6-1,0,100,toh,4.63
6-5,0,0,zoh,4.78
6-5,100,50,zoh,13.65
6-5,100,50,foh,10.86
6-5,100,50,soh,10.66
6-5,100,50,toh,10.63
6-5,200,100,zoh,24.75
6-5,200,100,foh,17.94
6-5,200,100,soh,16.75
6-5,200,100,toh,16.75
6-9,100,0,zoh,10.80
6-9,100,0,zoh_m,8.20
6-9,200,0,zoh,17.09
6-9,200,0,zoh_m,12.01
6-9,0,50,zoh,8.05
6-9,0,50,zoh_m,6.99
6-9,0,100,zoh,14.67
6-9,0,100,zoh_m,10.75
6-9,100,50,zoh,14.09
6-9,100,50,zoh_m,10.27
6-9,200,100,zoh,25.49
6-9,200,100,zoh_m,18.58
6-11,0,0,zoh_m,4.78
6-11,0,0,zoh,4.67
6-11,0,0,foh_m,4.78
6-11,0,0,foh,4.67
6-11,0,0,soh_m,4.78
6-11,0,0,soh,4.67
6-11,0,0,toh_m,4.78
6-11,0,0,toh,4.67
6-11,0,50,zoh_m,6.12
6-11,0,50,zoh,7.47
6-11,0,50,foh_m,4.69
6-11,0,50,foh,5.02
6-11,0,50,soh_m,4.81
6-11,0,50,soh,4.75
6-11,0,50,toh_m,4.70
6-11,0,50,toh,4.73
6-11,0,100,zoh_m,9.70
6-11,0,100,zoh,13.74
6-11,0,100,foh_m,4.76
6-11,0,100,foh,6.35
6-11,0,100,soh_m,4.57
6-11,0,100,soh,4.64
6-11,0,100,toh_m,4.43
6-11,0,100,toh,4.63
6-13,0,0,zoh,4.78
6-13,100,50,zoh_m,9.66
6-13,100,50,zoh,13.65
6-13,100,50,foh_m,7.99
6-13,100,50,foh,10.86
6-13,100,50,soh_m,8.01
6-13,100,50,soh,10.66
6-13,100,50,toh_m,7.99
6-13,100,50,toh,10.63
6-13,200,100,zoh_m,17.80
6-13,200,100,zoh,24.75
6-13,200,100,foh_m,11.95
6-13,200,100,foh,17.94
6-13,200,100,soh_m,11.68
6-13,200,100,soh,16.75
6-13,200,100,toh_m,11.49
6-13,200,100,toh,16.75
"""


def published_rows(tables=None) -> list[dict]:
    """The published simulation cells of ``tables`` (all by default), in table order."""
    rows = []
    for r in csv.DictReader(io.StringIO(_PUBLISHED)):
        if tables is None or r["table"] in tables:
            rows.append({"table": r["table"], "delay_ms": int(r["delay_ms"]),
                         "interval_cycles": int(r["interval_cycles"]), "method": r["method"],
                         "published_um": float(r["rms_um"])})
    return rows
