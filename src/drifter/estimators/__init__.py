"""State estimators: from what a drifter measures to the state its controller takes.

``make_estimator(name, params, **options)`` builds one; ``estimator_names()`` lists them:
``"kf"`` (linear Kalman filter), ``"ekf"`` (extended Kalman filter on the nonlinear
model, optionally with the trapped air as a state), ``"ekf-bank"`` (EKFs for still and
moving water side by side, the best-fitting one leading), ``"raw"`` (no estimation: readings
and a finite-difference velocity). The interface is :class:`Estimator`
(``reset()``, ``update(t, depth, actuator, u_c) -> x_hat``).
"""

from drifter.estimators.base import (
    REGISTRY,
    Estimator,
    EstimatorOptions,
    GaussianEstimator,
    GaussianOptions,
    estimator_names,
    make_estimator,
    register_estimator,
)

register_estimator("ekf", "drifter.estimators.ekf:EKF")
register_estimator("ekf-bank", "drifter.estimators.bank:EKFBank")
register_estimator("kf", "drifter.estimators.kf:KF")
register_estimator("raw", "drifter.estimators.raw:RawReadings")

__all__ = [
    "REGISTRY",
    "Estimator",
    "EstimatorOptions",
    "GaussianEstimator",
    "GaussianOptions",
    "estimator_names",
    "make_estimator",
    "register_estimator",
]
