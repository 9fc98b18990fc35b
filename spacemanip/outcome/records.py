"""A run's per-sample records as its metrics read them: the one formulation a
:class:`~spacemanip.outcome.results.Result`
and a campaign's row are both measured on (:func:`spacemanip.outcome.metrics.evaluate`).

:func:`run_records` makes a run's :class:`RunRecords` from a driver's records; a Result is built from them
(:func:`spacemanip.outcome.results.result_from_records`), a campaign's row is measured on them with no Result made
(:class:`Judged`): the time series a Result adds (every sample's sole tilt, the phases' labels) are what a
campaign does not keep, and a rerun's row is the campaign's, bit for bit, since both are measured here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from spacemanip.config.scenario import Scenario
from spacemanip.model.layout import Variant, variant
from spacemanip.outcome.verdict import Verdict

__all__ = ["TILT_BLOCK", "Judged", "RunRecords", "SampledRun", "push_start", "run_records", "sole_tilt"]


def sole_tilt(surface, sole: np.ndarray) -> np.ndarray:
    """The sole's signed tilt from ``surface``, rad, about its lateral axis, of each of the soles' normals ``sole``
    (n, 3; inertial): :attr:`Result.ee_tilt <spacemanip.outcome.results.Result.ee_tilt>` and
    :meth:`RunRecords.tilt_at`."""
    return np.arctan2(np.cross(surface.normal, sole) @ surface.lateral, sole @ surface.normal)


def push_start(push: np.ndarray, labelled: bool, touchdown: int) -> int | None:
    """The push's first sample: the first where ``push`` (per sample: the controller labels it ``"push"``) holds;
    a controller that labels no phase (``labelled`` False) pushes from sample ``touchdown``; None: it never pushed.
    """
    if not labelled:
        push = np.arange(len(push)) >= touchdown
    return int(np.argmax(push)) if push.any() else None


class SampledRun:
    """What a :class:`~spacemanip.outcome.results.Result` and a run's :class:`RunRecords` derive alike from their
    samples
    (one formula for both)."""

    scenario: Scenario
    t: np.ndarray
    q: np.ndarray
    z: np.ndarray
    contact_impulse: np.ndarray

    @property
    def variant(self) -> Variant:
        """The model variant that ran (``compliance.axes``): the places of q's and z's entries."""
        return variant(self.scenario.params.compliance.axes)

    @property
    def base_position(self) -> np.ndarray:
        return self.q[:, self.variant.q_index("x") : self.variant.q_index("z") + 1]

    @property
    def base_attitude(self) -> np.ndarray:
        """Quaternions (w, x, y, z) of the main body."""
        return self.q[:, self.variant.quaternion]

    @property
    def joints(self) -> np.ndarray:
        return self.q[:, self.variant.joints]

    @property
    def joint_rates(self) -> np.ndarray:
        return self.z[:, self.variant.joint_rates]

    @property
    def normal_force(self) -> np.ndarray:
        """The surface's mean normal force on the foot over each sample's period, N, signed (negative: it pulls).

        From ``contact_impulse`` (impacts included) along the surface's normal; 0 at the first sample.
        """
        J = self.contact_impulse
        dJ = np.empty(J.shape)  # np.diff's with the first row prepended (0), without the copy that prepends it
        dJ[:1] = 0.0
        np.subtract(J[1:], J[:-1], out=dJ[1:])
        dt = self.t[1] - self.t[0] if len(self.t) > 1 else 1.0
        return dJ @ self.scenario.surface.normal / dt


@dataclass
class Judged:
    """A run's metrics and verdict without its time series: what a campaign keeps of a run, its row (the series
    is ``spacemanip campaign rerun``'s, bit for bit).

    Parameters
    ----------
    scenario
        What ran.
    metrics, verdict
        :func:`spacemanip.outcome.metrics.evaluate`'s, as a :class:`~spacemanip.outcome.results.Result` of the run
        holds them.
    """

    scenario: Scenario
    metrics: dict[str, Any]
    verdict: Verdict


TILT_BLOCK = 64  # samples: RunRecords.tilt_at computes a sample's tilt in its block of this many (see there)


@dataclass
class RunRecords(SampledRun):
    """A run's per-sample records as :func:`spacemanip.outcome.metrics.evaluate` reads them, before (or without) its
    :class:`~spacemanip.outcome.results.Result`: what a campaign's row needs (:func:`run_records`; the attributes are
    a Result's).

    The phases are the driver's codes into ``phase_labels`` (a Result's per-sample labels are
    ``phase_labels[phase_codes]``), and the sole's tilt is computed at the samples asked for
    (:meth:`tilt_at`), not at every sample: the two costs a campaign's run does not need.

    Parameters
    ----------
    scenario, t, q, z, force, force_lateral, saturated, ee_position, contacts, slid, events, peak_force
        As :class:`~spacemanip.outcome.results.Result`'s.
    contact_impulse, stop_peak, depth_peak
        As :class:`~spacemanip.outcome.results.Result`'s.
    sole
        The sole's normal per sample (inertial).
    phase_labels, phase_codes
        The phases' labels by code, and per sample its code (None: ``phase_labels`` is per sample already).
    """

    scenario: Scenario
    t: np.ndarray
    q: np.ndarray
    z: np.ndarray
    force: np.ndarray
    force_lateral: np.ndarray
    saturated: np.ndarray
    ee_position: np.ndarray
    sole: np.ndarray
    contacts: np.ndarray
    slid: np.ndarray
    phase_labels: np.ndarray
    phase_codes: np.ndarray | None
    events: list  # spacemanip.errors.Event's
    peak_force: float
    contact_impulse: np.ndarray
    stop_peak: np.ndarray
    depth_peak: float | None = None

    def push_start_sample(self, touchdown: int) -> int | None:
        """:meth:`spacemanip.outcome.results.Result.push_start_sample`, from the phases' codes."""
        labels, codes = self.phase_labels, self.phase_codes
        if codes is None:
            return push_start(labels == "push", bool(np.any(labels != "")), touchdown)
        return push_start((labels == "push")[codes], bool((labels != "")[codes].any()), touchdown)

    def tilt_at(self, i: int) -> float:
        """The sole's signed tilt from the surface at sample ``i``, rad (:attr:`Result.ee_tilt`'s value there).

        Computed over the block of :data:`TILT_BLOCK` samples that holds ``i`` (blocks counted from sample 0),
        with the whole run's operations: the values are the whole run's, bit for bit (the products run through
        the same kernels on rows laid out alike; tests/test_metrics_reduced.py checks it over the envelope).
        """
        i = range(len(self.t))[i]  # negative and out-of-range indices as an array's
        start = i - i % TILT_BLOCK
        return float(sole_tilt(self.scenario.surface, self.sole[start : start + TILT_BLOCK])[i - start])


def run_records(
    scenario: Scenario,
    robot,
    *,
    x: np.ndarray,
    saturated: np.ndarray,
    contact_force: np.ndarray,
    fric: np.ndarray,
    phase: np.ndarray,
    events: list,
    peak: float,
    foot: np.ndarray | None = None,
    stop_peak: np.ndarray | None = None,
    depth_peak: float | None = None,
    phase_codes: np.ndarray | None = None,
) -> RunRecords:
    """A run's :class:`RunRecords` from its per-sample records (those of
    :func:`~spacemanip.outcome.results.result_from_records`, which makes its Result from them): its row is
    ``evaluate(run_records(...))``, with no Result made.

    Parameters
    ----------
    scenario, robot
        What ran.
    x, saturated, contact_force, fric, events, peak, foot, stop_peak, depth_peak
        As :func:`~spacemanip.outcome.results.result_from_records`'s.
    phase
        Per sample the phase's label; or, with ``phase_codes``, the labels by code.
    phase_codes
        Per sample the phase's code into ``phase`` (the driver's record), or None.
    """
    v = robot.variant  # the state's blocks: the variant's (compliance.axes)
    if stop_peak is None:
        stop_peak = np.abs(robot.end_stops(x[:, v.q_block], x[:, v.z_block])[3]).max(axis=0, initial=0.0)
    s = scenario.surface
    push = contact_force @ s.frame.T * np.array([-1.0, -1.0, 1.0])  # [along the fall line, lateral, into the surface]
    if foot is None:
        pos, R3 = robot.ee_pose(x[:, v.q_block])
        sole = R3[:, :, 2]
    else:
        pos, sole = foot[:, :3], foot[:, 3:]
    return RunRecords(
        scenario=scenario,
        t=np.arange(len(x)) * (1.0 / scenario.rates.force_sensor),
        q=x[:, v.q_block],
        z=x[:, v.z_block],
        force=np.stack([push[:, 2], push[:, 0]], axis=1),
        force_lateral=push[:, 1],
        saturated=saturated,
        ee_position=pos,
        sole=sole,
        contacts=fric[:, 0].round().astype(int),
        slid=fric[:, 2],
        phase_labels=np.asarray(phase),
        phase_codes=phase_codes,
        events=sorted(events, key=lambda e: e.t),  # stable: at a tie the driver's come first
        peak_force=peak,
        contact_impulse=x[:, v.impulse_block],
        stop_peak=stop_peak,
        depth_peak=depth_peak,
    )
