"""The C driver of the compliant closed loop (``closed_loop.c``) and its ``ctypes`` mirror.

:class:`ClosedLoop` owns one run's buffers: records, events and the generated
functions' work vectors.  ``ctypes`` releases the GIL during the call, so runs
in different threads proceed in parallel (:func:`spacemanip.simulation.simulate_batch`).
"""

from __future__ import annotations

import ctypes
from functools import cache

import numpy as np

from derive import closed_loop
from derive.closed_loop import NFRIC, NX
from derive.end_stops import JOINT_STOPS
from spacemanip.backend import library

DONE, NEED_COMMAND = 0, 1
EVENTS_FULL = -4
FAILURES = {
    -1: "state diverged",
    -2: "foot too deep into the surface",
    -3: "controller command is not finite",
    -4: "event buffer full",
    -5: "evaluation of a generated function failed",
}
EVENT_KINDS = ("touchdown", "lift-off", "slip", "stick", "phase", "end stop", "end stop left", "exhausted")

_D, _L, _P = ctypes.c_double, ctypes.c_longlong, ctypes.c_void_p


class Sim(ctypes.Structure):
    """Field by field the ``sm_sim`` struct of ``closed_loop.c``."""

    _fields_ = [
        *((name, _L) for name in ("n_samples", "per_ctrl", "n_sub", "external", "max_events", "aligned")),
        ("h_s", _D),
        *((name, _P) for name in ("p", "surface", "control")),
        ("limits", _D * 5),
        *((name, _L) for name in ("k", "resume", "saturated", "phase", "n_events", "pending")),
        ("x", _D * NX),
        ("fric", _D * NFRIC),
        ("cstate", _D * closed_loop.CSTATE_SIZE),
        ("u", _D * 5),
        ("raw", _D * 5),
        ("x_start", _D * NX),
        ("gap_start", _D),
        *((name, _D * 6) for name in ("reading", "wrench", "sensor_sum", "average", "foot")),
        *((name, _D * len(JOINT_STOPS)) for name in ("stop_depth", "stop_peak")),
        *((name, _D) for name in ("gap", "peak", "fail_t", "fail_value")),
        *((name, _P) for name in ("rec_x", "rec_u", "rec_force", "rec_fric", "rec_foot", "rec_flags")),
        *((name, _P) for name in ("event_t", "event_kind", "event_detail", "iw", "w")),
    ]


@cache
def _checked_library() -> ctypes.CDLL:
    """The compiled library, once its driver is checked against this module's and derive's layouts."""
    lib = library()
    expected = (
        NX,
        NFRIC,
        closed_loop.TOUCHING,
        closed_loop.SLIPPING,
        closed_loop.SLID,
        closed_loop.CSTATE_SIZE,
        closed_loop.CSTATE_SIZE - 1,  # "exhausted", the layout's last entry
        len(JOINT_STOPS),
    )
    layout = (ctypes.c_longlong * len(expected))()
    lib.sm_layout(layout)
    if lib.sm_struct_size() != ctypes.sizeof(Sim) or tuple(layout) != expected:
        raise RuntimeError("closed_loop.c's sm_sim or layout differs from spacemanip.native and derive/closed_loop.py")
    lib.sm_run.argtypes = lib.sm_start.argtypes = [ctypes.POINTER(Sim)]
    return lib


class ClosedLoop:
    """One compliant run: the driver's state and pre-allocated records of ``n_samples + 1`` samples.

    Parameters
    ----------
    p, surface, control
        The generated functions' parameter vectors (robot, ``SURFACE_LAYOUT``, ``CONTROL_LAYOUT``).
    limits
        Actuator limits ``[τ0 (3), τ1, f2]``.
    x0, fric0, cstate0
        Initial plant state ``[q, z, 0 (3)]``, contact state, controller state.
    external
        True: :meth:`run` returns at each control sample for a Python controller's command.
    aligned
        Run the functions specialized to the aligned geometry (:attr:`spacemanip.Robot.aligned_geometry`).
    """

    def __init__(
        self,
        p: np.ndarray,
        surface: np.ndarray,
        control: np.ndarray,
        limits: np.ndarray,
        x0: np.ndarray,
        fric0: np.ndarray,
        cstate0: np.ndarray,
        n_samples: int,
        per_ctrl: int,
        n_sub: int,
        h_s: float,
        external: bool,
        aligned: bool = False,
        max_events: int = 4096,
    ):
        self.lib = _checked_library()
        n = n_samples + 1
        self._keep = [np.ascontiguousarray(a, dtype=float) for a in (p, surface, control)]
        self.rec_x = np.empty((n, NX))  # every row is written (or the run raises)
        self.rec_u = np.empty((n, 5))
        self.rec_force = np.empty((n, 3))
        self.rec_fric = np.empty((n, 3))
        self.rec_foot = np.empty((n, 6))
        self.rec_flags = np.empty((n, 2), dtype=np.int64)
        self.event_t = np.zeros(max_events)
        self.event_kind = np.zeros(max_events, dtype=np.int64)
        self.event_detail = np.zeros(max_events, dtype=np.int64)
        n_iw, n_w = _L(), _L()
        self.lib.sm_work_size(ctypes.byref(n_iw), ctypes.byref(n_w))
        self.iw = np.zeros(max(n_iw.value, 1), dtype=np.int64)
        self.w = np.zeros(max(n_w.value, 1))
        s = Sim()
        s.n_samples, s.per_ctrl, s.n_sub, s.external, s.max_events = (
            n_samples,
            per_ctrl,
            n_sub,
            int(external),
            max_events,
        )
        s.aligned = int(aligned)
        s.h_s = h_s
        s.p, s.surface, s.control = (a.ctypes.data for a in self._keep)
        s.limits[:] = np.asarray(limits, dtype=float)
        s.x[:], s.fric[:], s.cstate[:] = x0, fric0, cstate0
        records = ("rec_x", "rec_u", "rec_force", "rec_fric", "rec_foot", "rec_flags")
        for name in (*records, "event_t", "event_kind", "event_detail"):
            setattr(s, name, getattr(self, name).ctypes.data)
        s.iw, s.w = self.iw.ctypes.data, self.w.ctypes.data
        self.sim = s
        self._check(self.lib.sm_start(ctypes.byref(s)))

    def _check(self, rc: int) -> int:
        if rc < 0:
            raise DriverError(rc, self.sim)
        return rc

    def run(self) -> int:
        """Advance to the end (``DONE``) or, with a Python controller, to its next sample (``NEED_COMMAND``)."""
        return self._check(self.lib.sm_run(ctypes.byref(self.sim)))

    def resume(self, raw: np.ndarray, phase: int) -> int:
        """Hand the Python controller's command (before saturation) to the driver and run on."""
        self.sim.raw[:] = raw
        self.sim.phase = phase
        self.sim.resume = 1
        return self.run()

    @property
    def events(self) -> list[tuple[float, str, int]]:
        """(time, kind, detail) of the driver's events, in order: detail is the rim point or the new phase."""
        n = self.sim.n_events
        return [
            (float(t), EVENT_KINDS[k], int(d))
            for t, k, d in zip(self.event_t[:n], self.event_kind[:n], self.event_detail[:n])
        ]


class DriverError(RuntimeError):
    """The C driver stopped: ``code`` (see ``FAILURES``), at ``t`` with the offending ``value``."""

    def __init__(self, code: int, sim: Sim):
        self.code, self.t, self.value = code, sim.fail_t, sim.fail_value
        super().__init__(f"{FAILURES.get(code, f'error {code}')} at t={sim.fail_t:.4f} s ({sim.fail_value:.3g})")


__all__ = ["DONE", "EVENTS_FULL", "NEED_COMMAND", "ClosedLoop", "DriverError"]
