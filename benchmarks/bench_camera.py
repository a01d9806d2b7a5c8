"""Cost of one camera measurement against a bare render, and the camera-in-the-loop speed.

Everything is measured in this run on this machine:

- per measurement: draw the target (dirty rect) + upload the texture + render + image
  formation (noise, quantisation) + detect, against a bare ``Renderer.render()`` of the
  same scene at the same size (``update_scene`` + ``render``, nothing else);
- the real-time factor of a 10 s run of the default sine with ``sensor.kind = "camera"``
  at 10 Hz vision (``interval_cycles = 50``), and of the same run on the encoder for
  scale.

Run ``python -m benchmarks.bench_camera`` (or ``make bench``).
"""

from __future__ import annotations

import time

import mujoco
import numpy as np

from twin.sim.assembly import assemble
from twin.sim.loop import simulate
from twin.scenario import load_scenario

__all__ = ["measure_frame", "measure_loop", "main"]


def measure_frame(width: int = 640, height: int = 480, n: int = 40) -> dict:
    """Median per-measurement cost (ms) of each stage and of a bare render, same renderer."""
    s = load_scenario("default", ['sensor.kind="camera"', f"sensor.camera_width_px={width}",
                                  f"sensor.camera_height_px={height}"])
    parts = assemble(s)
    sensor, plant = parts.sensor, parts.plant
    plant.reset([0.0, 0.0])
    data = plant.data
    cam, lcd, det = sensor.camera, sensor.display, sensor.detector
    stages = {k: [] for k in ("draw", "upload", "render", "image", "detect", "total", "bare_render")}
    for i in range(n):
        target = np.array([1e-3 * np.sin(0.1 * i), 0.5e-3 * np.cos(0.1 * i)])
        t0 = time.perf_counter()
        lcd.show(target)
        t1 = time.perf_counter()
        lcd.sync(cam.context)
        t2 = time.perf_counter()
        mujoco.mj_camlight(plant.model, data)
        grey = cam._grey(data)
        t3 = time.perf_counter()
        frame = cam.expose(grey.astype(np.float32))
        t4 = time.perf_counter()
        d = det.detect(frame)
        t5 = time.perf_counter()
        assert d.valid, d.reason
        # the baseline, interleaved so both see the same machine load
        b0 = time.perf_counter()
        cam.renderer.update_scene(data, camera=cam.cam_id)
        cam.renderer.render()
        b1 = time.perf_counter()
        for k, v in zip(stages, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4, t5 - t0, b1 - b0)):
            stages[k].append(v * 1e3)
    sensor.close()
    out = {k: float(np.median(v)) for k, v in stages.items()}
    out["ratio_to_bare_render"] = out["total"] / out["bare_render"]
    out["size"] = f"{width}x{height}"
    return out


def measure_loop(duration_s: float = 10.0, interval_cycles: int = 50) -> dict:
    """Real-time factor of the camera-in-the-loop default sine, and of the encoder run."""
    out = {}
    for label, ov in (("camera", ['sensor.kind="camera"', f"sensor.interval_cycles={interval_cycles}"]),
                      ("encoder", [])):
        s = load_scenario("default", ov + [f"run.duration_s={duration_s}"])
        t0 = time.perf_counter()
        parts = assemble(s)            # includes the (cached) calibration
        t_build = time.perf_counter() - t0
        r = simulate(s, parts=parts)
        out[label] = {"wall_s": r.wall_time_s, "build_s": t_build, "real_time_factor": duration_s / r.wall_time_s,
                      "frames": r.sensor_stats.get("frames", 0)}
        if label == "camera":
            parts.sensor.close()
    return out


def main() -> None:
    """Print the benchmark tables."""
    print("camera measurement cost (median ms per frame; ratio against a bare Renderer.render())")
    rows = [measure_frame(w, h) for w, h in ((320, 240), (640, 480))]
    keys = ("size", "draw", "upload", "render", "image", "detect", "total", "bare_render", "ratio_to_bare_render")
    print("  ".join(f"{k:>10}" for k in keys))
    for r in rows:
        print("  ".join(f"{r[k]:>10}" if isinstance(r[k], str) else f"{r[k]:>10.2f}" for k in keys))
    lp = measure_loop()
    print("\n10 s default sine, 10 Hz vision (interval 50 cycles) vs encoder:")
    for k, v in lp.items():
        print(f"  {k:8s} wall {v['wall_s']:.2f} s (+ build {v['build_s']:.2f} s), frames {v['frames']}, "
              f"real-time factor {v['real_time_factor']:.2f}x")


if __name__ == "__main__":  # pragma: no cover
    main()
