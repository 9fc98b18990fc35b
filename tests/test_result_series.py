"""A run's :class:`~spacemanip.outcome.results.Result` with the series no metric reads built when first read
(issue: speed, third stage): the same Result, bit for bit, as one built whole.

``simulate`` measures a run on its records (:func:`spacemanip.outcome.records.run_records`) and leaves the sole's
tilt, the per-sample phase labels and the slipping flags to be built when a caller reads them.  The reference here is
the Result as it was built before: every series computed from the same driver records by the formulas it used
(``sole_tilt`` of every sample's sole normal, the phase labels indexed by the driver's codes, ``fric[:, 1] > 0.5``),
and its metrics measured on that Result itself (:func:`spacemanip.outcome.metrics.evaluate` reads a Result as well).
"""

from __future__ import annotations

import copy
import math
import pickle

import numpy as np
import pytest

from spacemanip import Scenario, load_gains, paper_controller
from spacemanip.model.layout import PHASES
from spacemanip.outcome.metrics import evaluate
from spacemanip.outcome.records import sole_tilt
from spacemanip.run.simulation import simulate

FIELDS = (
    "t", "q", "z", "commands", "saturated", "force", "force_lateral", "ee_position", "ee_tilt", "contacts",
    "slipping", "slid", "phase", "contact_impulse", "stop_peak",
)  # fmt: skip


def _bits(a) -> bytes:
    a = np.asarray(a)
    return a.astype(str).tobytes() if a.dtype.kind in "US" else a.tobytes()


def _same(x, y) -> bool:
    if isinstance(x, float) and isinstance(y, float):
        return np.float64(x).view(np.uint64) == np.float64(y).view(np.uint64) or (math.isnan(x) and math.isnan(y))
    if isinstance(x, list) and isinstance(y, list):
        return len(x) == len(y) and all(_same(a, b) for a, b in zip(x, y))
    return x == y


CASES = {
    "paper, 30 s push": lambda: (Scenario.from_settings(push_duration=30.0), None, None),
    "flight, slope across the arm": lambda: (
        Scenario.flight(**{"surface.inclination_deg": 15.0, "surface.azimuth_deg": 90.0}),
        None,  # its own gains (data/flight_gains.toml, named by data/flight.toml)
        None,
    ),
    "rigid contact": lambda: (Scenario.from_settings(contact_model="rigid"), None, None),
    "Python controller": lambda: (Scenario.paper(), None, paper_controller(load_gains())),
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_result_is_the_one_built_whole_bit_for_bit(case):
    scenario, gains, controller = CASES[case]()
    result = simulate(scenario, gains=gains, controller=controller, duration=2.0 if controller else None)
    lazy = [name for name in ("ee_tilt", "phase", "slipping") if name not in result.__dict__]
    assert lazy == ["ee_tilt", "phase", "slipping"]  # not built by simulate: only when read
    given = result.__dict__["_series_from"]
    labels = given.phase_labels if given.phase_codes is None else given.phase_labels[given.phase_codes]
    whole = copy.copy(result)  # the reference: every series computed now, as the Result was built before
    whole.__dict__.update(
        ee_tilt=sole_tilt(scenario.surface, given.sole), phase=labels, slipping=given.fric[:, 1] > 0.5
    )
    assert set(np.unique(whole.phase)) <= set(PHASES)
    for name in FIELDS:
        a, b = getattr(result, name), getattr(whole, name)
        assert np.asarray(a).dtype == np.asarray(b).dtype and np.shape(a) == np.shape(b), name
        assert _bits(a) == _bits(b), name
    metrics, verdict = evaluate(whole)  # measured on the whole Result, as simulate measured it before
    assert metrics.keys() == result.metrics.keys()
    assert [k for k in metrics if not _same(metrics[k], result.metrics[k])] == []
    assert verdict == result.verdict


def test_a_result_with_lazy_series_pickles_copies_and_refuses_unknown_names():
    result = simulate(Scenario.paper(), duration=1.0)
    back = pickle.loads(pickle.dumps(result))
    assert _bits(back.ee_tilt) == _bits(result.ee_tilt) and list(back.phase) == list(result.phase)
    assert "ee_tilt" in result.__dict__  # read once, kept
    with pytest.raises(AttributeError, match="no attribute 'not_a_series'"):
        result.not_a_series  # noqa: B018
