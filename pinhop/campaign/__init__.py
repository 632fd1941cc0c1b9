"""The robustness campaign (issue 11): N trials per disturbance category, each M gait cycles,
run serially or as Dask tasks, summed up per category.

A trial (:func:`run_trial`) runs the gait plan on the plant of its :class:`TrialSpec`
(the nominal robot, or the model-error one) in the spec's world, with its pushes;
the controllers always run on the nominal model and the planner's mu. It *survives* when it runs
all its cycles (``GaitResult.ended == "cycles"``), every cycle advances at least half the
commanded step, and no cycle lasts more than twice the planned cycle time. A trial whose
simulation raises one of pinhop's errors (:class:`~pinhop.errors.PinhopError`: the event cap,
a non-finite state, a controller's non-finite torque, ...) has failed: ``ended`` is "error" and
``reason`` names the error, so the campaign counts it instead of losing it (and, on Dask, the
rest of the campaign with it); any other exception is a programming error and raises.

Executors: serial (``client=None``), or a ``dask.distributed`` client (:func:`dask_client`: a
LocalCluster on this machine, one thread per worker and BLAS threads 1, no dashboard; or a
scheduler's address). Each task gets the plan as JSON, so no worker re-plans.

Outputs (:func:`write_outputs`): ``robustness.json`` (the table, every trial, every push),
``robustness.csv`` (one row per category) and ``robustness.png`` (survival by category and by
disturbance size). :func:`replay` re-runs one trial from its category and seed
(:func:`run_trial_gait`: any spec's gait run, with its trajectory);
:func:`campaign_main` is the command line (``pinhop robustness``).
"""

from pinhop.campaign.cli import campaign_main
from pinhop.campaign.disturbances import (
    CATEGORIES,
    MODEL_BOUNDS,
    MU_LOW,
    PUSH_MAX,
    PUSH_PHASES,
    STEP_MAX,
    TrialSpec,
    category_seeds,
    sample_trial,
)
from pinhop.campaign.files import format_table, write_outputs
from pinhop.campaign.runner import CSV_COLUMNS, Campaign, campaign_specs, dask_client, run_campaign
from pinhop.campaign.trials import TrialResult, replay, run_trial, run_trial_gait, survival

__all__ = [
    "CATEGORIES",
    "CSV_COLUMNS",
    "MODEL_BOUNDS",
    "MU_LOW",
    "PUSH_MAX",
    "PUSH_PHASES",
    "STEP_MAX",
    "Campaign",
    "TrialResult",
    "TrialSpec",
    "campaign_main",
    "campaign_specs",
    "category_seeds",
    "dask_client",
    "format_table",
    "replay",
    "run_campaign",
    "run_trial",
    "run_trial_gait",
    "sample_trial",
    "survival",
    "write_outputs",
]
