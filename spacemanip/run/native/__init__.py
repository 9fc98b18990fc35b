"""The C drivers of the closed loop (``compliant_loop.c``, ``rigid_loop.c``) and their ``ctypes`` face.

:class:`Driver` owns one run's buffers, compliant or rigid: records, events
and the generated functions' work vectors.  :class:`Model` and :class:`Sim` are
the faces of the drivers' constant model and a run's data (``sm_sim.h``),
made from the header and checked field by field against the compiled
structs when the library loads (:func:`check_struct`).  ``ctypes`` releases the GIL during the call, so runs
in different threads proceed in parallel (:func:`spacemanip.run.simulation.simulate_batch`);
:func:`run_lanes` runs several in one thread, their control periods in one
SIMD call of the generated ``closed_loop_period_lanes`` (``derive/lanes.py``).
"""

from __future__ import annotations

import ctypes
import signal
import threading
import weakref
from functools import cache

import numpy as np

from spacemanip.model.backend import variant_library
from spacemanip.model.layout import EVENT_KINDS, FAILURES, LOOP_VARIANT, STATUS, Variant
from spacemanip.run.native.sim import RECORD_BYTES, RECORD_FLAGS, RECORDS, Model, Sim, check_struct, faces, records

__all__ = [
    "DONE",
    "EVENTS_FULL",
    "INTERRUPTED",
    "NEED_COMMAND",
    "RECORDS",
    "RECORD_BYTES",
    "RECORD_FLAGS",
    "Driver",
    "DriverError",
    "Model",
    "Sim",
    "check_struct",
    "interrupt_all",
    "lanes",
    "run_lanes",
    "sensor_offset",
]

DONE, NEED_COMMAND, EVENTS_FULL, INTERRUPTED = (
    STATUS[k] for k in ("DONE", "NEED_COMMAND", "EVENTS_FULL", "INTERRUPTED")
)
_ACTIVE: weakref.WeakSet = weakref.WeakSet()  # the runs in progress, for interrupt_all


@cache
def _checked_library(v: Variant = LOOP_VARIANT) -> ctypes.CDLL:
    """The compiled drivers of variant ``v``, once their structs are checked against their :func:`faces`.

    A part not derived for the variant (``Variant.parts``: the rigid model, the lanes) is not in its library.
    """
    lib = variant_library(v.axes)
    check_struct(lib, v)
    face = faces(v)["sm_sim"]
    lib.sm_run.argtypes = lib.sm_start.argtypes = lib.sm_plant_start.argtypes = [ctypes.POINTER(face)]
    lib.sm_plant_step.argtypes = [ctypes.POINTER(face), ctypes.c_void_p]
    lib.sm_table_step.argtypes = [ctypes.POINTER(face), ctypes.c_void_p, ctypes.c_void_p]
    if v.axes == 1 or v.derived("rigid"):
        lib.sm_rigid_run.argtypes = lib.sm_rigid_start.argtypes = [ctypes.POINTER(face)]
        lib.sm_rigid_step.argtypes = [ctypes.POINTER(face), ctypes.c_void_p]
    if v.axes == 1 or v.derived("lanes"):
        lib.sm_run_lanes.argtypes = [
            ctypes.c_void_p,
            ctypes.c_int,
            ctypes.c_int,
            ctypes.c_int,
            ctypes.c_int,
            ctypes.c_void_p,
        ]
    return lib


class Driver:
    """One run of a C driver, compliant or rigid: its state and pre-allocated records of ``n_samples + 1`` samples.

    Parameters
    ----------
    p, surface, control
        The generated functions' parameter vectors (robot, ``SURFACE_LAYOUT``, ``CONTROL_LAYOUT``).
    limits
        Actuator limits ``[τ0 (3), τ1, f2]``.
    x0, fric0, cstate0
        Initial plant state ``[q, z, 0 (3)]``, contact state, controller state.
    n_samples, per_ctrl, n_sub, h_s
        Sensor samples to run, sensor samples per control sample, RK4 substeps per sensor sample, the sensor
        period (s).
    external
        True: :meth:`run` returns at each control sample for a Python controller's command.
    aligned
        Run the functions specialized to the aligned geometry (:attr:`spacemanip.Robot.aligned_geometry`).
    max_events
        Room in the event log.
    sensor
        The force sensor's errors (:class:`spacemanip.config.scenario.Sensor`; none when None).
    realtime
        Pace the samples by the wall clock (absolute deadlines every ``h_s``) and record, per sample,
        how late it started (``rec_late``) and its compute time up to the next sample (``rec_compute``), s.
    rigid
        The rigid model's constants (``RIGID_LAYOUT``, :func:`spacemanip.run.rigid_contact.rigid_vector`): the run is
        the rigid driver's (``rigid_loop.c``, one step per sensor sample; ``fric0`` and ``n_sub`` unused), else
        the compliant one's.
    variant
        The model variant (``compliance.axes``) the inputs are for: its drivers run them.

    Attributes
    ----------
    model
        The run's constant ``sm_model``: what the drivers read and never write.
    sim
        The run's data, ``sm_sim``: counters, state, records, the rigid contact's mode (``sim.contact``) and
        the pacing (``sim.pacing``).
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
        sensor=None,
        realtime: bool = False,
        rigid: np.ndarray | None = None,
        variant: Variant = LOOP_VARIANT,
    ):
        if rigid is not None and not (variant.axes == 1 or variant.derived("rigid")):
            raise ValueError(f"compliance.axes = {variant.axes}: the rigid contact model does not support it yet")
        self.variant = variant
        self.lib = _checked_library(variant)
        n = n_samples + 1
        self._keep = [np.ascontiguousarray(a, dtype=float) for a in (p, surface, control)]
        self.rigid = rigid is not None
        for name, columns in records(variant):  # every row is written (or the run raises)
            setattr(self, name, np.empty((n, columns)))
        self.rec_flags = np.empty((n, len(RECORD_FLAGS)), dtype=np.int64)
        self.event_t = np.zeros(max_events)
        self.event_kind = np.zeros(max_events, dtype=np.int64)
        self.event_detail = np.zeros(max_events, dtype=np.int64)
        self.event_value = np.zeros(max_events)
        n_iw, n_w = ctypes.c_longlong(), ctypes.c_longlong()
        self.lib.sm_work_size(ctypes.byref(n_iw), ctypes.byref(n_w))
        self.iw = np.zeros(max(n_iw.value, 1), dtype=np.int64)
        self.w = np.zeros(max(n_w.value, 1))
        m = self.model = faces(variant)["sm_model"]()
        m.n_samples, m.per_ctrl, m.n_sub, m.external, m.max_events = (
            n_samples,
            per_ctrl,
            n_sub,
            int(external),
            max_events,
        )
        m.aligned = int(aligned)
        m.h_s = h_s
        m.p, m.surface, m.control = (a.ctypes.data for a in self._keep)
        m.limits[:] = np.asarray(limits, dtype=float)
        s = faces(variant)["sm_sim"]()
        s.model = ctypes.addressof(m)  # kept alive by self.model
        s.x[:], s.fric[:], s.cstate[:] = x0, fric0, cstate0
        for name in (
            *(r for r, _ in records(variant)),
            "rec_flags",
            "event_t",
            "event_kind",
            "event_detail",
            "event_value",
        ):
            setattr(s, name, getattr(self, name).ctypes.data)
        s.iw, s.w = self.iw.ctypes.data, self.w.ctypes.data
        if realtime:
            self.rec_late, self.rec_compute = np.full(n, np.nan), np.full(n, np.nan)
            m.realtime, s.pacing.late, s.pacing.compute = 1, self.rec_late.ctypes.data, self.rec_compute.ctypes.data
        if sensor is not None:
            m.sensor_std[:], m.sensor_bias[:], m.noise_seed = sensor.std, sensor.bias, sensor.noise_seed
        if self.rigid:
            self._keep.append(np.ascontiguousarray(rigid, dtype=float))
            m.rigid = self._keep[-1].ctypes.data
        self.sim = s
        self._check((self.lib.sm_rigid_start if self.rigid else self.lib.sm_start)(ctypes.byref(s)))

    def _check(self, rc: int) -> int:
        if rc == INTERRUPTED:
            raise KeyboardInterrupt
        if rc < 0:
            raise DriverError(rc, self.sim)
        return rc

    def run(self) -> int:
        """Advance to the end (``DONE``) or, with a Python controller, to its next sample (``NEED_COMMAND``).

        Ctrl-C stops it within a sample: on the main thread a whole run goes
        to a helper thread, so that Python sees the interrupt while C runs,
        and sets the driver's ``interrupt`` flag (then ``KeyboardInterrupt``);
        other threads' runs stop when :func:`interrupt_all` sets theirs.  A
        process that ignores Ctrl-C (a campaign's worker) runs it directly.
        """
        _ACTIVE.add(self)
        run = self.lib.sm_rigid_run if self.rigid else self.lib.sm_run
        try:
            interruptible = signal.getsignal(signal.SIGINT) is signal.default_int_handler
            if self.model.external or not interruptible or threading.current_thread() is not threading.main_thread():
                return self._check(run(ctypes.byref(self.sim)))
            box: list[int] = []
            worker = threading.Thread(target=lambda: box.append(run(ctypes.byref(self.sim))), daemon=True)
            worker.start()
            try:
                while worker.is_alive():
                    worker.join(0.05)
            except KeyboardInterrupt:
                self.sim.interrupt = 1
                worker.join()
                raise
            return self._check(box[0])
        finally:
            _ACTIVE.discard(self)

    @property
    def lane_ready(self) -> bool:
        """Whether :func:`run_lanes` takes this run (the paper's controller, aligned geometry, one control sample
        per sensor sample, not paced in real time)."""
        m = self.model
        lanes_derived = self.variant.axes == 1 or self.variant.derived("lanes")
        return (
            lanes_derived
            and not self.rigid
            and not m.external
            and m.aligned != 0
            and m.per_ctrl == 1
            and not m.realtime
        )

    def plant_start(self) -> None:
        """The plant alone (``sm_plant.h``): start at the initial state (its contact update; rigid: no contact)."""
        start = self.lib.sm_rigid_start if self.rigid else self.lib.sm_plant_start
        self._check(start(ctypes.byref(self.sim)))

    def plant_step(self, command: np.ndarray) -> None:
        """One sensor period of the full plant with ``command`` [τ0 (3), τ1, f2] held (saturated).

        A rigid plant starts where :class:`Driver` left it (``sm_rigid_start``: no contact, no
        stop held), or again at :meth:`plant_start`; a compliant one after :meth:`plant_start`.
        """
        u = _vector(command, 5, "command")
        step = self.lib.sm_rigid_step if self.rigid else self.lib.sm_plant_step
        self._check(step(ctypes.byref(self.sim), u.ctypes.data))

    def table_step(self, command: np.ndarray, reading: np.ndarray) -> None:
        """One sensor period of the simulator table: ``command`` and the sensor's ``reading`` (foot frame) held."""
        u, w = _vector(command, 5, "command"), _vector(reading, 6, "reading")
        self._check(self.lib.sm_table_step(ctypes.byref(self.sim), u.ctypes.data, w.ctypes.data))

    def interrupt(self) -> None:
        """Ask the driver to stop at its next sample (from any thread)."""
        self.sim.interrupt = 1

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

    @property
    def event_values(self) -> np.ndarray:
        """Each event's value, in order: a rigid impact's impulse (N s) or a stop impact's speed, else 0."""
        return self.event_value[: self.sim.n_events].copy()


def lanes() -> int:
    """Runs per call of the period over SIMD lanes (``SM_LANES``)."""
    return int(_checked_library().sm_lanes())


def run_lanes(loops: list[Driver]) -> list[int | Exception]:
    """Run ``loops`` to their ends, :func:`lanes` at a time in one instruction stream; each one's outcome.

    Runs go in order of their substeps per sample, :func:`lanes` to a group of one model variant (the paper's
    hinge, the gimbal): a group's samples take as many substep calls as its run of the most substeps takes, a
    run of fewer sitting out the calls past its own.

    A run's outcome is ``DONE`` or the :class:`DriverError` (``KeyboardInterrupt`` for an interrupt) that
    :meth:`Driver.run` would raise.  Every run must be :attr:`Driver.lane_ready`.  The trajectories
    are those of :meth:`Driver.run` to rounding: the lanes compute the contact in every RK4 stage
    (exactly zero when the foot is clear) where the scalar path skips it.

    Parameters
    ----------
    loops
        The runs, started (as :class:`Driver` leaves them).
    """
    width = lanes()
    bad = [i for i, loop in enumerate(loops) if not loop.lane_ready]
    if bad:
        raise ValueError(f"loops: run {bad[0]} cannot run in lanes (see Driver.lane_ready)")
    out: list[int | Exception | None] = [None] * len(loops)
    groups = []
    for variant in dict.fromkeys(loop.variant for loop in loops):  # a group's runs share one variant's drivers
        members = (i for i, loop in enumerate(loops) if loop.variant == variant)
        order = sorted(members, key=lambda i: loops[i].model.n_sub)
        groups += [order[k : k + width] for k in range(0, len(order), width)]
    for members in groups:
        group = [loops[i] for i in members]
        lib = group[0].lib
        sims = (ctypes.c_void_p * len(group))(*(ctypes.addressof(loop.sim) for loop in group))
        status = (ctypes.c_int * len(group))()
        p, surface, control = group[0]._keep
        for loop in group:
            _ACTIVE.add(loop)
        try:
            lib.sm_run_lanes(sims, len(group), p.size, surface.size, control.size, status)
        finally:
            for loop in group:
                _ACTIVE.discard(loop)
        for i, loop, rc in zip(members, group, status):
            out[i] = KeyboardInterrupt() if rc == INTERRUPTED else DriverError(rc, loop.sim) if rc < 0 else rc
    return out


def _vector(a, n: int, name: str) -> np.ndarray:
    """``a`` as n contiguous doubles (what the C side reads), or a ValueError naming it."""
    v = np.ascontiguousarray(a, dtype=float)
    if v.shape != (n,):
        raise ValueError(f"{name}: expected {n} numbers, got shape {v.shape}")
    return v


def sensor_offset(sensor, k: int) -> np.ndarray:
    """The force sensor's error at sample ``k``: bias + noise, from the C driver's counter-based generator.

    Parameters
    ----------
    sensor
        A :class:`spacemanip.config.scenario.Sensor`.
    k
        The sample.
    """
    lib = _checked_library()
    out, std, bias = np.zeros(6), np.ascontiguousarray(sensor.std), np.ascontiguousarray(sensor.bias)
    lib.sm_sensor_offset(
        ctypes.c_longlong(sensor.noise_seed),
        ctypes.c_longlong(k),
        std.ctypes.data_as(ctypes.c_void_p),
        bias.ctypes.data_as(ctypes.c_void_p),
        out.ctypes.data_as(ctypes.c_void_p),
    )
    return out


def interrupt_all() -> None:
    """Stop every run in progress at its next sample (a batch's threads, on Ctrl-C)."""
    for loop in list(_ACTIVE):
        loop.interrupt()


class DriverError(RuntimeError):
    """The C driver stopped: ``code`` (see ``FAILURES``), at ``t`` with the offending ``value``.

    Parameters
    ----------
    code
        The driver's status.
    sim
        Its state (time and value of the failure).
    """

    def __init__(self, code: int, sim: Sim):
        self.code, self.t, self.value = code, sim.fail_t, sim.fail_value
        super().__init__(f"{FAILURES.get(code, f'error {code}')} at t={sim.fail_t:.4f} s ({sim.fail_value:.3g})")
