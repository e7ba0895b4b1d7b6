"""Gradient-based tuners on top of jflex (optax).

`tune_lqr` tunes the LQR weights through the differentiable chain (Riccati solve → closed-loop
modes → ZVD shapers → rollout); `make_problem` / `make_loss` give the same loss to a notebook
user who brings an objective or an optimiser loop of their own. `identify_plant` fits plant
values to records (output error, with covariances) and `design_experiment` designs the
excitation for them by gradient (D-, A- or E-optimal).
"""

import jflex as _jflex  # noqa: F401  (enables float64)

from ._chain import design_chain as design_chain
from ._experiment_design import Setting as Setting
from ._experiment_design import design_experiment as design_experiment
from ._experiment_design import noise_levels as noise_levels
from ._identification import identify_plant as identify_plant
from ._objective import aggregate as aggregate
from ._objective import settle_objective as settle_objective
from ._problem import make_loss as make_loss
from ._problem import make_problem as make_problem
from ._problem import perturbed_plants as perturbed_plants
from ._problem import start_params as start_params
from ._spec import TuningSpec as TuningSpec
from ._spec import tuning_spec as tuning_spec
from ._tune import Tuner as Tuner
from ._tune import TuneResult as TuneResult
from ._tune import evaluate as evaluate
from ._tune import tune_lqr as tune_lqr
from ._tune import tuned_config as tuned_config
