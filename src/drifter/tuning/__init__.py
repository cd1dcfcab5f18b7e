"""Tuning: choosing a controller's options by running it.

- :mod:`drifter.tuning.grid`: the paper's procedures (Sec. IV-B, IV-C), staged sweeps
  over fixed grids of dives and ascents on :func:`drifter.simulate`: ``drifter tune
  mccmpc | mpc | mpc-conservative | dobc``; the controllers' defaults are their picks;
- :mod:`drifter.tuning.study`: an Optuna study whose every trial runs a whole campaign
  (:mod:`drifter.campaign`) and scores it by an objective: ``drifter tune --optuna``
  (needs the ``campaign`` extra).

The grid needs only the closed loop; the study needs the campaign machinery, so this
package sits above :mod:`drifter.campaign`, and the studies of :mod:`drifter.experiments`
(the reproduction's Table 1 at the paper's picks) take the grid's results from here.
"""
