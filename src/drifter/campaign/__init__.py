"""Campaigns: Monte Carlo over controllers, setpoints and drifters, resumable, local or on Dask.

- :mod:`~drifter.campaign.spec`: the spec file, checked, and its runs (each with a stable
  ``run_id``);
- :mod:`~drifter.campaign.execute`: one run, a batch of runs (what a worker does);
- :mod:`~drifter.campaign.store`: the results folder (committed Parquet batches, the
  trajectories, the lock);
- :mod:`~drifter.campaign.runner`: a campaign run to the end, on local processes or Dask;
- :mod:`~drifter.campaign.report`: tables and figures of a campaign's results.

Optuna tuning of a controller on a campaign objective is :mod:`drifter.tuning.study`.

Needs the ``campaign`` extra (``pip install 'drifter[campaign]'``).
"""
