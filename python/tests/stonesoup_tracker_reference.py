"""Stone Soup's multi-target trackers on scans that bearing-nav recorded
(``bn_sim.record_scans``): GNN (``GNNWith2DAssignment``) and JPDA over its
extended Kalman filter, with bearing-nav's gates and probabilities, and the
GOSPA metric both are scored with.

Stone Soup ships no bearing-only track initiator (``SimpleMeasurementInitiator``
needs a reversible measurement model, and a bearing has no range). The
reference therefore starts a track the way a Stone Soup user would have to:
one Gaussian along the bearing (``BearingInitiator``), at ``range_mean`` from
the agent with ``range_std`` along it, ``range_mean * bearing_std`` across
it, zero velocity with ``velocity_std``. bearing-nav starts a bank of such
filters over its range interval instead.

Track book-keeping is bearing-nav's, on Stone Soup's tracks: every live
track (tentative or confirmed) enters the one association of each scan; a
step is a hit when a scan updated the track (JPDA: when its probability of
no detection is below 1/2); confirmation by ``confirm_hits`` of the last
``confirm_window`` steps; deletion after ``tentative_misses`` (tentative) or
``confirmed_misses`` (confirmed) steps without a hit, when the position
spread exceeds ``max_position_std``, or when a tentative track outlives its
window; a bearing inside the gate of a confirmed track (JPDA: one the tracks
claim with a total probability of 0.2 or more) starts no track. What
bearing-nav has beyond this, and the reference does not: the range bank, the
log-likelihood-ratio score that confirms and deletes, and the merging of
duplicate tracks.

Each agent's scan of a step is taken in agent order at the step's time (the
second and later agents' predictions are over zero time), as bearing-nav's
``central`` tracker does.
"""

from __future__ import annotations

import datetime
import math
import time

import numpy as np
from scipy.optimize import linear_sum_assignment
from stonesoup.base import Property
from stonesoup.dataassociator.neighbour import GNNWith2DAssignment
from stonesoup.dataassociator.probability import JPDAwithEHM2
from stonesoup.gater.distance import DistanceGater
from stonesoup.hypothesiser.distance import DistanceHypothesiser
from stonesoup.hypothesiser.probability import PDAHypothesiser
from stonesoup.initiator.base import Initiator
from stonesoup.measures import Mahalanobis
from stonesoup.models.measurement.nonlinear import Cartesian2DToBearing
from stonesoup.models.transition.linear import (
    CombinedLinearGaussianTransitionModel,
    ConstantVelocity,
)
from stonesoup.predictor.kalman import ExtendedKalmanPredictor
from stonesoup.types.array import StateVector
from stonesoup.types.detection import Detection
from stonesoup.types.hypothesis import SingleHypothesis
from stonesoup.types.track import Track
from stonesoup.types.update import GaussianStateUpdate
from stonesoup.updater.kalman import ExtendedKalmanUpdater
from stonesoup.updater.probability import PDAUpdater

START = datetime.datetime(2000, 1, 1)

#: bearing-nav's tracker defaults (``[estimators.gnn-ekf]``, docs/targets.md)
#: that the reference shares.
DEFAULTS = dict(
    accel_psd=2.0, gate=16.0, velocity_std=3.0, confirm_hits=3, confirm_window=5,
    tentative_misses=3, confirmed_misses=50, max_position_std=200.0,
)

#: The reference's own settings, the best of a small sweep on trial 0 of
#: ``configs/eval/targets-3-team.toml`` at seed 0, 300 steps, GNN (GOSPA
#: over the last 150 steps): a range prior of 10, 20 or 40 m (spread equal
#: to the range) and confirmation by 6 of 8, 8 of 10 or 10 of 12 steps.
#: bearing-nav's own 3 of 5 confirmed dozens of ghost and clutter tracks
#: here: it relies on its likelihood-ratio score, which Stone Soup lacks.
REFERENCE = dict(range_mean=20.0, range_std=20.0, confirm_hits=10, confirm_window=12)


class BearingInitiator(Initiator):
    """One Gaussian track per bearing, ``range_mean`` out along it (see the
    module docs). Stone Soup's ``Initiator`` interface."""

    range_mean: float = Property(doc="Range of the new track's mean (m)")
    range_std: float = Property(doc="Its spread along the bearing (m)")
    velocity_std: float = Property(doc="Its velocity spread (m/s)")
    bearing_std: float = Property(doc="The bearing noise (rad)")

    def initiate(self, detections, timestamp, **kwargs):
        r, sr, sv, sb = self.range_mean, self.range_std, self.velocity_std, self.bearing_std
        tracks = set()
        for det in detections:
            a = float(det.state_vector[0])
            off = np.asarray(det.measurement_model.translation_offset, dtype=float).ravel()
            u = np.array([np.cos(a), np.sin(a)])
            n = np.array([-u[1], u[0]])
            p = off + r * u
            pos = sr**2 * np.outer(u, u) + (r * sb) ** 2 * np.outer(n, n)
            covar = np.zeros((4, 4))
            covar[np.ix_([0, 2], [0, 2])] = pos
            covar[1, 1] = covar[3, 3] = sv**2
            mean = StateVector([p[0], 0.0, p[1], 0.0])
            tracks.add(Track([GaussianStateUpdate(
                mean, covar, SingleHypothesis(None, det), timestamp=timestamp,
            )]))
        return tracks


def _scans(rec, k, bearing_std):
    """The detections of each agent's scan at step ``k``, in agent order."""
    t = START + datetime.timedelta(seconds=k * rec["dt"])
    noise = np.array([[bearing_std**2]])
    out = []
    for a in range(rec["scan_count"].shape[1]):
        p = rec["agent_position"][k, a].astype(float)
        model = Cartesian2DToBearing(
            ndim_state=4, mapping=(0, 2), noise_covar=noise,
            translation_offset=StateVector([p[0], p[1]]),
        )
        dets = set()
        for j in range(int(rec["scan_count"][k, a])):
            b = rec["scan_bearing"][k, a, j].astype(float)
            angle = float(np.arctan2(b[1], b[0]))
            dets.add(Detection(StateVector([angle]), timestamp=t, measurement_model=model))
        out.append((t, dets))
    return out


def _gated(det, tracks, updater, gate):
    """True when ``det`` is within ``gate`` (squared, normalised) of one of
    ``tracks``' predicted bearings."""
    model = det.measurement_model
    z = float(det.state_vector[0])
    for track in tracks:
        pred = updater.predict_measurement(track.state, measurement_model=model)
        nu = math.remainder(z - float(pred.state_vector[0]), 2 * math.pi)
        if nu * nu <= gate * float(pred.covar[0, 0]):
            return True
    return False


class _Held:
    """A Stone Soup track with bearing-nav's M-of-N book-keeping."""

    def __init__(self, track):
        self.track, self.hits, self.misses, self.age, self.confirmed = track, [True], 0, 0, False


def run_tracker(rec, association, *, dt, bearing_std, detection_probability, clutter_rate,
                range_mean, range_std, accel_psd, gate, velocity_std, confirm_hits,
                confirm_window, tentative_misses, confirmed_misses, max_position_std,
                start_gate="confirmed", steps=None, timings=None):
    """Runs Stone Soup's ``association`` (``"gnn"`` or ``"jpda"``) tracker
    over the recording; returns the confirmed tracks' positions per step
    (a list of ``[n_k, 2]`` arrays). With a list ``timings``, appends
    ``(live tracks, bearings, seconds)`` for every scan: its association,
    updates and track starts."""
    rec = dict(rec, dt=dt)
    transition = CombinedLinearGaussianTransitionModel(
        [ConstantVelocity(accel_psd), ConstantVelocity(accel_psd)]
    )
    predictor = ExtendedKalmanPredictor(transition)
    updater = ExtendedKalmanUpdater(None)
    gate_sigma = float(np.sqrt(gate))
    if association == "gnn":
        associator = GNNWith2DAssignment(DistanceHypothesiser(
            predictor, updater, measure=Mahalanobis(), missed_distance=gate_sigma,
        ))
    elif association == "jpda":
        # Its mixture-reduction path: the innovation path multiplies a
        # probability by a `Bearing`, which Stone Soup 1.9 cannot.
        updater = PDAUpdater(None, gm_method=True)
        associator = JPDAwithEHM2(DistanceGater(
            PDAHypothesiser(
                predictor, updater,
                clutter_spatial_density=clutter_rate / (2 * np.pi),
                prob_detect=detection_probability,
                # The probability that a true bearing falls inside a gate of
                # `gate_sigma` standard deviations (one dimension).
                prob_gate=math.erf(gate_sigma / math.sqrt(2)),
            ),
            measure=Mahalanobis(), gate_threshold=gate_sigma,
        ))
    else:
        raise ValueError(association)
    start = BearingInitiator(range_mean, range_std, velocity_std, bearing_std)
    held = []
    positions = []
    n = rec["scan_count"].shape[0] if steps is None else steps
    for k in range(n):
        hit = {id(h): False for h in held}
        for t, dets in _scans(rec, k, bearing_std):
            t0 = time.perf_counter()
            live = len(held)
            if dets:
                # The scan's agent: a missed-detection hypothesis has no
                # measurement to take it from.
                updater.measurement_model = next(iter(dets)).measurement_model
            by_track = {h.track: h for h in held}
            associations = associator.associate(set(by_track), dets, t)
            used, claimed = set(), {}
            for track, hyp in associations.items():
                h = by_track[track]
                if association == "gnn":
                    if hyp:
                        track.append(updater.update(hyp))
                        used.add(hyp.measurement)
                        hit[id(h)] = True
                    else:
                        track.append(hyp.prediction)
                else:
                    track.append(updater.update(hyp))
                    missed = sum(float(x.probability) for x in hyp if not x)
                    total = sum(float(x.probability) for x in hyp)
                    if total > 0 and missed / total < 0.5:
                        hit[id(h)] = True
                    for x in hyp:
                        if x and total > 0:
                            claimed[x.measurement] = (
                                claimed.get(x.measurement, 0.0) + float(x.probability) / total
                            )
            # A bearing the tracks claim with a total probability of 0.2 or
            # more starts no track (bearing-nav's rule).
            used |= {d for d, c in claimed.items() if c >= 0.2}
            free = dets - used
            if start_gate != "none":
                # A bearing inside the gate of a (confirmed) track starts none.
                gating = [h.track for h in held if h.confirmed or start_gate == "any"]
                free = {d for d in free if not _gated(d, gating, updater, gate)}
            for tr in start.initiate(free, t):
                h = _Held(tr)
                held.append(h)
                hit[id(h)] = True
            if timings is not None:
                timings.append((live, len(dets), time.perf_counter() - t0))
        kept = []
        for h in held:
            if h.age > 0:
                h.hits = (h.hits + [hit[id(h)]])[-confirm_window:]
            h.misses = 0 if hit[id(h)] else h.misses + 1
            if not h.confirmed and sum(h.hits) >= confirm_hits:
                h.confirmed = True
            c = np.asarray(h.track.covar, dtype=float)
            spread = c[0, 0] + c[2, 2]
            dead = (
                h.misses >= (confirmed_misses if h.confirmed else tentative_misses)
                or not np.isfinite(spread)
                or spread >= 2 * max_position_std**2
                or (not h.confirmed and h.age + 1 >= confirm_window)
            )
            h.age += 1
            if not dead:
                kept.append(h)
        held = kept
        positions.append(np.array(
            [[float(h.track.state_vector[0]), float(h.track.state_vector[2])]
             for h in held if h.confirmed]
        ).reshape(-1, 2))
    return positions


def one_scan(association, *, dt, bearing_std, detection_probability, clutter_rate,
             accel_psd, gate, repeats=200, **_):
    """The median time (s) of one scan update by Stone Soup's tracker:
    predict, associate and update 3 confirmed tracks with a scan of 5
    bearings (the 3 targets and 2 false ones), in the scene of
    ``benches/tracker_step.rs`` (agent on a 10 m circle about target 0,
    targets at (0, 0), (-14, -14), (-14, 14), step 300)."""
    transition = CombinedLinearGaussianTransitionModel(
        [ConstantVelocity(accel_psd), ConstantVelocity(accel_psd)]
    )
    predictor = ExtendedKalmanPredictor(transition)
    gate_sigma = float(np.sqrt(gate))
    if association == "gnn":
        updater = ExtendedKalmanUpdater(None)
        associator = GNNWith2DAssignment(DistanceHypothesiser(
            predictor, updater, measure=Mahalanobis(), missed_distance=gate_sigma,
        ))
    else:
        updater = PDAUpdater(None, gm_method=True)
        associator = JPDAwithEHM2(DistanceGater(
            PDAHypothesiser(
                predictor, updater, clutter_spatial_density=clutter_rate / (2 * np.pi),
                prob_detect=detection_probability,
                prob_gate=math.erf(gate_sigma / math.sqrt(2)),
            ),
            measure=Mahalanobis(), gate_threshold=gate_sigma,
        ))
    k = 300
    agent = 10.0 * np.array([math.cos(k * dt), math.sin(k * dt)])
    targets = np.array([[0.0, 0.0], [-14.0, -14.0], [-14.0, 14.0]])
    c = 0.7 * k
    angles = [math.atan2(*(t - agent)[::-1]) for t in targets]
    angles += [math.atan2(math.sin(c), math.cos(c)), math.atan2(math.cos(2 * c), math.sin(2 * c))]
    t0 = START + datetime.timedelta(seconds=(k - 1) * dt)
    t1 = START + datetime.timedelta(seconds=k * dt)
    model = Cartesian2DToBearing(
        ndim_state=4, mapping=(0, 2), noise_covar=np.array([[bearing_std**2]]),
        translation_offset=StateVector(list(agent)),
    )
    updater.measurement_model = model
    dets = {Detection(StateVector([a]), timestamp=t1, measurement_model=model) for a in angles}
    times = []
    for _ in range(repeats):
        tracks = {
            Track([GaussianStateUpdate(
                StateVector([p[0], 0.0, p[1], 0.0]), np.diag([0.05, 0.05, 0.05, 0.05]),
                SingleHypothesis(None, next(iter(dets))), timestamp=t0,
            )])
            for p in targets
        }
        start = time.perf_counter()
        associations = associator.associate(tracks, dets, t1)
        for track, hyp in associations.items():
            if association == "gnn":
                track.append(updater.update(hyp) if hyp else hyp.prediction)
            else:
                track.append(updater.update(hyp))
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def gospa(truths, tracks, c=10.0, p=2.0):
    """GOSPA with alpha = 2 (Rahman, García-Fernández, Svensson): its
    distance, localisation part (p-th power), missed and false counts."""
    n, m = len(truths), len(tracks)
    if n == 0 or m == 0:
        d = (0.5 * c**p * (n + m)) ** (1 / p)
        return d, 0.0, n, m
    dist = np.linalg.norm(truths[:, None, :] - tracks[None, :, :], axis=-1)
    cost = np.minimum(dist, c) ** p
    rows, cols = linear_sum_assignment(cost)
    near = dist[rows, cols] < c
    loc = float(cost[rows, cols][near].sum())
    assigned = int(near.sum())
    missed, false = n - assigned, m - assigned
    d = (loc + 0.5 * c**p * (missed + false)) ** (1 / p)
    return d, loc, missed, false


def mean_gospa(truth, tracks, settle_step, c=10.0, p=2.0):
    """The mean GOSPA distance over steps ``settle_step..`` (bearing-nav's
    ``targets.gospa``): ``truth`` is ``[S, M, 2]``, ``tracks`` a list of
    ``[n_k, 2]``."""
    ds = [gospa(truth[k], tracks[k], c, p)[0] for k in range(settle_step, len(tracks))]
    return float(np.mean(ds))


def recorded_tracks(rec, agent=0):
    """bearing-nav's confirmed tracks of ``agent`` per step, as ``[n_k, 2]``."""
    ids = rec["track_id"][:, agent]
    pos = rec["track_position"][:, agent]
    return [pos[k][ids[k] >= 0] for k in range(ids.shape[0])]
