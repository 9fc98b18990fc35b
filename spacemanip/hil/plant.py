"""The plant alone, one force-sensor period a call (``sm_plant.h``): full robot or simulator table.

The same C as :func:`spacemanip.simulate` runs (``spacemanip/run/native/plant_api.c`` and the compliant
steps it shares), without its controller and records: a caller (a test bench, an FMU's master, a
real-time loop) supplies the actuator commands, and in table mode the force sensor's reading, period by period.
"""

from __future__ import annotations

import numpy as np

from spacemanip.config.robot import Robot
from spacemanip.config.scenario import Scenario
from spacemanip.model.layout import FRIC, N_RIM
from spacemanip.run.case import Case, plant_case
from spacemanip.run.native import Driver

__all__ = ["MODES", "Plant", "plant"]

MODES = ("full", "table")


class Plant:
    """A plant in its current state; :meth:`step` advances it one sensor period.

    Parameters
    ----------
    loop
        The driver's state (a :class:`spacemanip.run.native.Driver`), started.
    mode
        ``"full"`` (commands in, the contact computed) or ``"table"`` (commands and a measured reading in).
    period
        The sensor period, s.
    """

    def __init__(self, loop: Driver, mode: str, period: float):
        self._loop, self.mode, self.period = loop, mode, period

    def step(self, command: np.ndarray, reading: np.ndarray | None = None) -> None:
        """Advance one period with ``command`` [τ0 (3, base frame), τ1, f2] held (and, in table mode, ``reading``).

        Raises :class:`spacemanip.run.native.DriverError` when the plant fails (diverges, sinks, a non-finite command).
        """
        if self.mode == "table":
            if reading is None:
                raise TypeError("reading: the simulator table is driven by the force sensor's reading (6)")
            self._loop.table_step(command, reading)
        else:
            if reading is not None:
                raise TypeError("reading: the full plant computes its own contact; pass only the command")
            self._loop.plant_step(command)

    @property
    def t(self) -> float:
        """Time of the current state, s."""
        return self._loop.sim.k * self.period

    @property
    def x(self) -> np.ndarray:
        """The state ``[q, z, impulse (3)]`` of the case's variant (22 entries, 24 with the gimbal; a copy)."""
        return np.array(self._loop.sim.x)

    @property
    def reading(self) -> np.ndarray:
        """The force sensor's reading now (foot frame; in table mode, the last one given)."""
        return np.array(self._loop.sim.reading)

    @property
    def wrench(self) -> np.ndarray:
        """The surface's wrench on the end effector at its contact point, inertial (full mode)."""
        return np.array(self._loop.sim.wrench)

    @property
    def gap(self) -> float:
        """The lowest rim point's height over the surface, m (negative: in contact; full mode)."""
        return float(self._loop.sim.gap)

    @property
    def foot(self) -> np.ndarray:
        """The contact point and the sole's normal, inertial (full mode)."""
        return np.array(self._loop.sim.foot)

    @property
    def contact(self) -> tuple[int, bool, float]:
        """Rim points touching, whether any slips, and the most any has slid so far, m (full mode)."""
        fric = np.array(self._loop.sim.fric)
        touching, slipping = (fric[FRIC[k] : FRIC[k] + N_RIM] for k in ("touching", "slipping"))
        return (
            round(float(touching.sum())),
            bool(np.any(slipping > 0.5)),
            float(fric[FRIC["slid"] : FRIC["slid"] + N_RIM].max()),
        )

    @property
    def saturated(self) -> bool:
        """Whether the last command was clipped at an actuator's limit."""
        return bool(self._loop.sim.saturated)

    @property
    def stop_peak(self) -> np.ndarray:
        """The most each joint [θ1, d, φ] has gone past its travel so far, m or rad."""
        return np.array(self._loop.sim.stop_peak)

    @property
    def events(self) -> list[tuple[float, str, int]]:
        """(time, kind, detail) of the plant's events so far."""
        return self._loop.events


def plant(scenario: Scenario | Case | None = None, robot: Robot | None = None, mode: str = "full") -> Plant:
    """The plant of ``scenario`` (the paper's case when None) at its initial state.

    Parameters
    ----------
    scenario
        The case: robot parameters, surface, approach, rates; or a :class:`~spacemanip.run.case.Case` prepared
        (:func:`~spacemanip.run.case.prepare`, :func:`~spacemanip.run.case.plant_case`), whose robot it takes.
    robot
        Its robot (built from ``scenario.params`` when None; not with a Case, which has its own).
    mode
        ``"full"``: the whole plant driven by actuator commands; ``"table"``: the simulator table of the
        paper's Section 5, the main body and the arm driven by a measured end-effector wrench.
    """
    if mode not in MODES:
        raise ValueError(f"mode: must be one of {', '.join(MODES)}, got {mode!r}")
    if isinstance(scenario, Case):
        if robot is not None:
            raise TypeError("robot: a prepared Case carries its own")
        case = scenario
    else:
        case = plant_case(scenario, robot)
    inputs = case.inputs(stepped=True)  # the caller is the controller
    loop = Driver(*inputs.args(), external=True, aligned=case.robot.aligned_geometry, variant=case.robot.variant)
    if mode == "full":
        loop.plant_start()
    return Plant(loop, mode, inputs.h_s)
