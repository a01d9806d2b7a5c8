"""``twin stability``: how large may the model input corrector gain Kp2 be?

The loop of the modified Smith predictor (Fig. 6-13) -- plant G, model Gm, PI, the
corrector um = u + Kp2 em^, the vision delay and the intermittent interval -- is linear
(below the 10 V limit) and *periodic*: a vision sample every P control cycles.  Its
stability is decided by the **monodromy matrix** M, the state-transition matrix over one
interval: x(k0 + P) = M x(k0).  The loop is stable iff the spectral radius rho(M) < 1.

**How M is built.**  Not from a hand-derived state space (which could disagree with the
code) but from the twin's own classes by linearity: the plant
(:class:`~twin.plants.TransferFunctionPlant`), the PI (:class:`~twin.control.pi.PILaw`,
limit lifted), the :class:`~twin.control.smith.SmithPredictor` and the sensor timing
(:class:`~twin.sensing.timing.MeasurementSchedule`) are built with one *axis per state
variable*.  The axes are independent copies of the same loop, so setting the state of
axis i to the i-th unit vector and running P cycles on a zero reference gives column i
of M.  The state is every number the future depends on:

- plant and model transfer functions: input and output histories (``DiscreteTF.state``);
- the PI integrator;
- the model outputs remembered at cycles still awaiting their measurement
  (``SmithPredictor.model_output_at``, the window a delayed sample reaches back into);
- the Smith predictor's sample streams (plant and model samples of the path prediction,
  the held residual for ZOH; ``SmithPredictor.sample_streams``);
- the measurements in flight in the delay line (``MeasurementSchedule.in_flight``).

The sample *times* are not state: after a warm-up they repeat every interval.

The bound is found by scanning Kp2 on a log grid for the first gain with rho >= 1 and
bisecting.  At Kp2 = 0 rho is exactly 1: an offset of the model output never decays
(it is measured, held in the residual and cancels in x' = ym + em), so without the
corrector the model's integrator is marginal; the corrector is what makes it decay.

The bound is then checked by :func:`confirm` with the ordinary loop
(:func:`twin.sim.loop.simulate`, ``plant.kind = "transfer-function"``) just below and just
above it.

:func:`appendix_b` reworks the dissertation's App. B (continuous models, no delay), and
:func:`robustness_map` draws the classic Smith predictor robustness picture: rho over
a grid of model velocity-gain and time-constant mismatch, per controller.

Examples
--------
With continuous, undelayed feedback the loop factors into the PI loop and the
model-corrector loop 1 + Kp2 Gm(z), whose root locus leaves the unit circle at
Kp2 ~ 70 V/mm for Eq. 5.3:

>>> setup = LoopSetup(delay_cycles=0, interval_cycles=1)
>>> round(kp2_bound(setup).kp2_max, 1)
69.9
"""

from .appendix_b import APPB_BOUND, appendix_b
from .bound import BoundResult, confirm, kp2_bound
from .command import add_arguments, plot_robustness, plot_stability, run_command, run_stability, setups_from_scenario
from .lifted_loop import DEFAULT_SETUP, MARGINAL_TOL, LoopSetup, analytic_continuous_radius, monodromy, spectral_radius
from .robustness import ROBUSTNESS_CONTROLLERS, mismatched_model, robustness_map

__all__ = [
    "LoopSetup",
    "monodromy",
    "spectral_radius",
    "BoundResult",
    "kp2_bound",
    "analytic_continuous_radius",
    "confirm",
    "appendix_b",
    "mismatched_model",
    "robustness_map",
    "ROBUSTNESS_CONTROLLERS",
    "setups_from_scenario",
    "run_stability",
    "DEFAULT_SETUP",
    "MARGINAL_TOL",
    "plot_stability",
    "plot_robustness",
    "add_arguments",
    "run_command",
    "APPB_BOUND",
]
