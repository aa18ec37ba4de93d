"""Road-roughness estimation from a suspension level signal (Lundström 2009, ch. 3, 5, 6).

numpy and scipy only: no MuJoCo, Gymnasium or CAN modules, matplotlib only inside the
plot functions (:mod:`truckroad_sim.estimator.plot`).

* :class:`QuarterCar` / :class:`TabulatedResponse`: the suspension model or data.
* :class:`LevelSignal`: the input (arrays, a Drive-like object, a mapping of series).
* :func:`method1`: road PSD, ISO class, RMS class, with guards; in the distance domain
  when the speed varies (accelerations, stops).
* :mod:`~truckroad_sim.estimator.guards`: checks from the signal itself (an undeclared
  low-pass from the spectrum's roll-off, the quantisation step, the non-linear regime).
* :func:`method2`, :func:`method2_compensated`: band-pass RMS index, plain and
  compensated for speed and load (:func:`method2_compensated_varying` by blocks when the
  speed varies).
* :func:`estimate_along`: every N metres over windows of consecutive segments.
* :func:`rts_smooth`: the thesis's Kalman + RTS smoother (optional preprocessing).
* :func:`sensitivity`: thesis chapter 6 from exact derivatives.
* :func:`simulate_level`: the open-loop oracle (road through the linear model).
* :class:`ParameterPrior`: a data-sheet prior (nominal values, tolerances) plus the
  VW axle load -> the model a real truck's estimator can use.
"""

from truckroad_sim.estimator.along import AlongResult, Estimate, estimate, estimate_along, model_for
from truckroad_sim.estimator.method1 import (
    THESIS_BAND,
    THESIS_RMS_BAND,
    EstimationError,
    Method1Config,
    Method1Result,
    RefusedBand,
    method1,
    method1_signal,
)
from truckroad_sim.estimator.method2 import (
    CompensatedResult,
    Method2Result,
    method2,
    method2_compensated,
    method2_compensated_varying,
)
from truckroad_sim.estimator.model import (
    PARAMETERS,
    FrequencyResponse,
    QuarterCar,
    TabulatedResponse,
)
from truckroad_sim.estimator.oracle import drive_open_loop, simulate_level
from truckroad_sim.estimator.prior import THESIS_PRIOR, ParameterPrior
from truckroad_sim.estimator.sensitivity import Sensitivity, log_sensitivity, sensitivity
from truckroad_sim.estimator.signals import LevelSignal
from truckroad_sim.estimator.smoothing import rts_smooth

__all__ = [
    "PARAMETERS",
    "THESIS_BAND",
    "THESIS_PRIOR",
    "THESIS_RMS_BAND",
    "AlongResult",
    "CompensatedResult",
    "Estimate",
    "EstimationError",
    "FrequencyResponse",
    "LevelSignal",
    "Method1Config",
    "Method1Result",
    "Method2Result",
    "ParameterPrior",
    "QuarterCar",
    "RefusedBand",
    "Sensitivity",
    "TabulatedResponse",
    "drive_open_loop",
    "estimate",
    "estimate_along",
    "log_sensitivity",
    "method1",
    "method1_signal",
    "method2",
    "method2_compensated",
    "method2_compensated_varying",
    "model_for",
    "rts_smooth",
    "sensitivity",
    "simulate_level",
]
