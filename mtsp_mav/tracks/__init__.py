"""Target tracks: recorded sources (CSV, .tlog) and the per-target Kalman estimator.

`estimate` is pure and imports no MAVLink; `sources` (which does) is imported explicitly.
"""
from .estimate import (Estimate, EstimatorConfig, NoiseModel, TrackEstimator, TrackState, priors_from_scenario,
                       prior)

__all__ = ["Estimate", "EstimatorConfig", "NoiseModel", "TrackEstimator", "TrackState", "priors_from_scenario",
           "prior"]
