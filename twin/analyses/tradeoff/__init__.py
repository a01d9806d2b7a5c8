"""``twin tradeoff``: the dissertation's Fig. 7-1 made quantitative.

Averaging N camera frames per measurement lowers the vision measurement error, but the
frames take time: the processing time grows with N, and with it the feedback delay and
the intermittent interval (no output during processing).  The prediction error grows;
their sum has an optimal operating point (Wong 2011, p.118-119, Fig. 7-1).

**Timing model** (:class:`TimingModel`)::

    processing time  T(N) = base_ms + N * frame_ms
    delay            = T(N)                    (capture to release)
    interval         = T(N) / control period   (the dissertation's delay = interval)

``frame_ms`` is the cost of one more frame (exposure/readout at the camera's frame rate
plus its share of processing); ``base_ms`` the rest (transfer, fitting, hand-over).
The defaults, 60 ms + 20 ms per frame, put N = 2 at the dissertation's 100 ms | 50 cycles.

**Accuracy model** (:class:`CameraAccuracy`): per camera configuration the per-axis
1-sigma error of one measurement averaging N frames is::

    sigma(N)^2 = sigma_sys^2 + sigma_rand^2 / N

``sigma_rand`` is the frame-to-frame noise averaging removes, ``sigma_sys`` what it does
not (calibration residual, pixel-locking of the centroid, the drawn target's sub-pixel
error).  Both are fitted to the *camera path's measured accuracy*: static poses rendered
through the table camera and measured with OpenCV, N = 1, 4, 16 frames, the same procedure
as :func:`twin.analyses.accuracy.accuracy_table` but at each swept configuration
(:func:`measure_accuracy`, cached under ``$TWIN_CACHE``).  ``accuracy = "model"`` instead
scales ``twin/camera_accuracy.json`` (the emulated sensor's default noise) by the square
root of the pixel size, with no floor: no rendering, for quick runs and tests.

**The sweep** runs the scenario (its plant, trajectory and controller; a PI or encoder
scenario is switched to ``modified-smith/interp2+corrector`` with emulated vision) at every
N with ``sensor.kind = "emulated"``, ``averaging = 1`` and ``noise_um = sigma(N)``:

- *prediction error*: the tracking error with perfect measurements at that timing
  (noise 0): what delay and interval cost;
- *vision error*: the RMS planar measurement error the sensor reported;
- *total*: the tracking error with the noisy measurements (mean square over seeds).

and reports the N with the lowest total per camera.  ``--camera`` re-runs the optimum of
the scenario's own camera with the rendered camera (``sensor.kind = "camera"``,
``averaging = N``) as a check of the emulation (MuJoCo plant only).

Examples
--------
>>> t = TimingModel(base_ms=60.0, frame_ms=20.0)
>>> t.processing_ms(2), t.interval_cycles(2, 0.002)
(100.0, 50)
>>> a = CameraAccuracy("640x480", sigma_sys_um=0.1, sigma_rand_um=1.0)
>>> round(a.sigma_um(4), 4)
0.5099
"""

from .command import add_arguments, plot_tradeoff, run_command
from .points import DEFAULT_NS, TimingModel, TradeoffResult, run_tradeoff, tradeoff_scenario
from .vision_error import CameraAccuracy, camera_accuracies, measure_accuracy, model_accuracy

__all__ = [
    "TimingModel",
    "CameraAccuracy",
    "measure_accuracy",
    "model_accuracy",
    "camera_accuracies",
    "tradeoff_scenario",
    "TradeoffResult",
    "run_tradeoff",
    "plot_tradeoff",
    "DEFAULT_NS",
    "add_arguments",
    "run_command",
]
