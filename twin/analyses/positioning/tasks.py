"""The tasks of a positioning test and where its results go: runs on the task engine, the document, the files.

:func:`positioning_tasks` builds (and checks) every run's scenario before any run;
:func:`execute` hands the tasks to the engine (:class:`~twin.analyses.engine.Pool`), with a
progress bar per run here or one over the runs on a pool, and queues the follow-ups a
result asks for (the loop's "after" runs once its table is known).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from ...paths import atomic_write_text
from ...progress import cycle_progress, progress_bar
from ...sim.safety import check_scenario
from .plots import plot_angles, plot_positioning
from .report import evaluate_axis, injected_values, write_csv
from .runs import instrument_scenario, positioning_scenario

__all__ = ["positioning_tasks", "run_task", "execute", "positioning_document", "write_positioning"]


def _label(setup: str) -> str:
    return re.sub(r"[^A-Za-z0-9+@.-]", "_", setup)


def positioning_tasks(s, setups, plans: dict, folder: Path, stage: str = "", bars: bool = False,
                      vision_of=None) -> list:
    """The pool tasks of a test: one per set-up and axis (its scenario built and checked here);
    ``vision_of``: the scenario whose vision measures a set-up on the encoders (default ``s``)."""
    tasks = []
    for setup in setups:
        for axis, plan in plans.items():
            program = plan.write_program(folder)
            sc = positioning_scenario(s, setup, plan, program)
            instrument = instrument_scenario(sc, vision_of or s) if sc.sensor.kind == "encoder" else None
            check_scenario(instrument or sc)          # the travel, and the LCD the camera must see
            label = f"{stage + ' ' if stage else ''}{setup} {axis}"
            bar = (lambda label=label, n=sc.n_cycles: cycle_progress(label, n)) if bars else None
            tasks.append(("positioning", stage, setup, plan, sc, instrument, bar))
    return tasks


def run_task(task):
    """The loop's pool function: a positioning run, a circle run, or a calibration pass."""
    kind = task[0]
    if kind == "positioning":
        from .runs import run_axis  # noqa: PLC0415
        return run_axis(task[2:])
    if kind == "circle":
        from .circle import run_circle  # noqa: PLC0415
        return run_circle(task[2:])
    if kind == "calibrate":
        from ..calibrate import calibrate  # noqa: PLC0415
        s, make_progress = task[2], task[3]
        return calibrate(s, progress=make_progress() if make_progress else None)[0].to_dict()
    raise ValueError(kind)  # pragma: no cover


def execute(tasks: list, pool, then=None) -> list:
    """``[(task, result)]`` of every task and follow-up (``then(task, result) -> tasks``), on ``pool``;
    a bar per run here, or one over the runs on a pool."""
    serial = not pool.remote and pool.workers <= 1
    total = [len(tasks)]
    bar = None if serial else progress_bar(len(tasks), "positioning-test", "run")
    done = []

    def follow(i, value):
        more = then(tasks[i], value) if then is not None else []
        tasks.extend(more)
        total[0] += len(more)
        if bar is not None and more:
            bar.total = total[0]
        return more

    with pool:
        for i, value in pool.as_completed(run_task, list(tasks), then=follow, more_to_come=then is not None):
            done.append((tasks[i], value))
            if bar is not None:
                bar.update()
    if bar is not None:
        bar.close()
    return done


def positioning_document(s, setups, plans: dict, results: dict, wall_s: float) -> dict:
    """``positioning.json`` (:mod:`~twin.analyses.positioning.report`) of ``results[setup][axis]``."""
    setup_docs = {name: {"axes": {a: evaluate_axis(plans[a], results[name][a], s.machine) for a in plans}} for name in setups}
    first = results[setups[0]][next(iter(plans))]
    timing = {name: {a: {"simulated_s": round(results[name][a]["simulated_s"], 3),
                         "wall_s": round(results[name][a]["wall_s"], 3)} for a in plans} for name in setups}
    return {"test": {"scenario": s.name, "standard": "ISO 230-2:2014, linear (standard) test cycle",
                     "runs": next(iter(plans.values())).runs, "plans": {a: p.to_dict() for a, p in plans.items()},
                     "setups": list(setups), "instrument": first["vision"],
                     "timing": {"runs": timing, "command_wall_s": round(wall_s, 3)}},
            "axes": setup_docs[setups[0]]["axes"], "setups": setup_docs, "injected": injected_values(s)}


def write_positioning(doc: dict, results: dict, plans: dict, out: Path) -> list[Path]:
    """``positioning.json``, ``positioning.csv`` and the plots; returns the plot paths."""
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "positioning.json", json.dumps(doc, indent=2) + "\n")
    write_csv({name: {a: (plans[a], results[name][a]) for a in plans} for name in results}, out / "positioning.csv",
              angles="angles_urad" in doc["injected"])
    plots = []
    for i, (name, rec) in enumerate(doc["setups"].items()):
        for a, axis_doc in rec["axes"].items():
            if axis_doc["status"] != "ok":
                continue
            path = out / (f"positioning-{a}.png" if i == 0 else f"positioning-{_label(name)}-{a}.png")
            plot_positioning(plans[a], results[name][a], axis_doc, path,
                             f"ISO 230-2 positioning test of {a}: {doc['test']['scenario']}, {name}")
            plots.append(path)
            if axis_doc.get("angles"):
                path = path.with_name(path.stem + "-angles.png")
                plot_angles(plans[a], results[name][a], axis_doc["angles"], path,
                            f"angles in the positioning test of {a}: {doc['test']['scenario']}, {name}")
                plots.append(path)
    return plots
