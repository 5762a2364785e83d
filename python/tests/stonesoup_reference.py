"""Stone Soup's EKF, UKF and particle filter set up exactly as bearing-nav's
(``bn_estimators::filter``): the same constant-velocity model, bearing
noise, prior and time step. Shared by the agreement test
(``test_stonesoup.py``) and the timing script (``benches/stonesoup_compare.py``).

State order differs: Stone Soup's is ``[x, vx, y, vy]``, bearing-nav's
``[x, y, vx, vy]``; everything returned here is in bearing-nav's order.
Stone Soup has no outlier gate: ``innovation_gate`` is accepted (so that one
parameter set serves both) and ignored; pass 1e30 to bearing-nav.
"""

from __future__ import annotations

import datetime

import numpy as np

from stonesoup.models.measurement.nonlinear import Cartesian2DToBearing
from stonesoup.models.transition.linear import (
    CombinedLinearGaussianTransitionModel,
    ConstantVelocity,
)
from stonesoup.predictor.kalman import ExtendedKalmanPredictor, UnscentedKalmanPredictor
from stonesoup.predictor.particle import ParticlePredictor
from stonesoup.resampler.particle import ESSResampler, SystematicResampler
from stonesoup.types.array import StateVector, StateVectors
from stonesoup.types.detection import Detection
from stonesoup.types.hypothesis import SingleHypothesis
from stonesoup.types.state import GaussianState, ParticleState
from stonesoup.updater.kalman import ExtendedKalmanUpdater, UnscentedKalmanUpdater
from stonesoup.updater.particle import ParticleUpdater

# bearing-nav [x, y, vx, vy] <- Stone Soup [x, vx, y, vy]
TO_BN = [0, 2, 1, 3]
START = datetime.datetime(2026, 1, 1)


def _prior(p0, v0, position_std, velocity_std):
    mean = StateVector([p0[0], v0[0], p0[1], v0[1]])
    covar = np.diag([position_std**2, velocity_std**2, position_std**2, velocity_std**2])
    return GaussianState(mean, covar, timestamp=START)


def run_gaussian(kind, bearing, agent_position, *, dt, accel_psd, bearing_std,
                 initial_position, position_std, velocity_std, innovation_gate=None):
    """Runs Stone Soup's EKF (``kind="ekf"``) or UKF (``"ukf"``) over one
    trial; returns the posterior means ``[T, 4]`` and covariances ``[T, 4, 4]``
    in bearing-nav's state order."""
    transition = CombinedLinearGaussianTransitionModel(
        [ConstantVelocity(accel_psd), ConstantVelocity(accel_psd)]
    )
    if kind == "ekf":
        predictor, updater = ExtendedKalmanPredictor(transition), ExtendedKalmanUpdater(None)
    elif kind == "ukf":
        predictor, updater = UnscentedKalmanPredictor(transition), UnscentedKalmanUpdater(None)
    else:
        raise ValueError(kind)
    state = _prior(initial_position, (0.0, 0.0), position_std, velocity_std)
    noise = np.array([[bearing_std**2]])
    means, covars = [], []
    for k in range(len(bearing)):
        t = START + datetime.timedelta(seconds=k * dt)
        model = Cartesian2DToBearing(
            ndim_state=4, mapping=(0, 2), noise_covar=noise,
            translation_offset=StateVector([agent_position[k][0], agent_position[k][1]]),
        )
        angle = float(np.arctan2(bearing[k][1], bearing[k][0]))
        det = Detection(StateVector([angle]), timestamp=t, measurement_model=model)
        pred = predictor.predict(state, timestamp=t)
        state = updater.update(SingleHypothesis(pred, det))
        m = np.asarray(state.state_vector, dtype=float).ravel()
        c = np.asarray(state.covar, dtype=float)
        means.append(m[TO_BN])
        covars.append(c[np.ix_(TO_BN, TO_BN)])
    return np.array(means), np.array(covars)


def run_particle(bearing, agent_position, *, dt, accel_psd, bearing_std, initial_position,
                 position_std, velocity_std, particles=1000, seed=0, threshold=0.5,
                 innovation_gate=None):
    """Stone Soup's bootstrap particle filter (systematic resampling when the
    ESS falls below ``threshold * particles``); returns the weighted means
    ``[T, 4]`` in bearing-nav's order.

    Stone Soup's particle predictor and systematic resampler draw from
    NumPy's global random state, so that is seeded with ``seed`` too:
    without it the reference differs from run to run."""
    rng = np.random.default_rng(seed)
    np.random.seed(seed)
    transition = CombinedLinearGaussianTransitionModel(
        [ConstantVelocity(accel_psd), ConstantVelocity(accel_psd)]
    )
    predictor = ParticlePredictor(transition)
    resampler = ESSResampler(threshold=threshold * particles, resampler=SystematicResampler())
    updater = ParticleUpdater(measurement_model=None, resampler=resampler)
    prior = _prior(initial_position, (0.0, 0.0), position_std, velocity_std)
    samples = rng.multivariate_normal(np.asarray(prior.state_vector).ravel(), prior.covar,
                                      size=particles)
    state = ParticleState(StateVectors(samples.T),
                          log_weight=np.full(particles, -np.log(particles)), timestamp=START)
    noise = np.array([[bearing_std**2]])
    means = []
    for k in range(len(bearing)):
        t = START + datetime.timedelta(seconds=k * dt)
        model = Cartesian2DToBearing(
            ndim_state=4, mapping=(0, 2), noise_covar=noise,
            translation_offset=StateVector([agent_position[k][0], agent_position[k][1]]),
        )
        angle = float(np.arctan2(bearing[k][1], bearing[k][0]))
        det = Detection(StateVector([angle]), timestamp=t, measurement_model=model)
        pred = predictor.predict(state, timestamp=t)
        state = updater.update(SingleHypothesis(pred, det))
        means.append(np.asarray(state.mean, dtype=float).ravel()[TO_BN])
    return np.array(means)
