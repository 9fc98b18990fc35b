"""Nothing crashes the process: each class that once killed the interpreter, run in a process of its own.

A child runs the call and reports a refusal the way the command line does (one line on stderr, exit 2); the
test asserts that exit and the message, never a signal (a negative return code: SIGFPE was −8, exit 136 in a
shell).  Before issue 27 the controller rates below killed the interpreter with SIGFPE (the period count
``round(1000 / rate)`` wrapped to 0 in the driver's ``long long`` and ``k % 0`` trapped).
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

CHILD = textwrap.dedent(
    """
    import sys
    from spacemanip import simulate
    from spacemanip.run.control import paper_controller
    from spacemanip.run.native import DriverError

    class AtRate:
        def __init__(self, rate):
            self.rate, self.inner = rate, paper_controller()
        def reset(self, robot, scenario, q0):
            self.inner.reset(robot, scenario, q0)
        def update(self, t, m):
            return self.inner.update(t, m)

    def bypass(field, value):
        # Python's checks bypassed: the C driver alone meets the bad value
        from dataclasses import replace
        from spacemanip import Robot, Scenario, load_gains
        from spacemanip.run.native import Driver
        from spacemanip.run.case import loop_inputs
        s = Scenario.paper()
        robot = Robot(s.params)
        case = loop_inputs(s, robot, load_gains(), duration=0.1)
        loop = Driver(*case.args(), external=False, aligned=robot.aligned_geometry)
        setattr(loop.model, field, value)  # the run's constant model
        loop.run()

    try:
        exec(sys.argv[1])
    except (ValueError, TypeError, DriverError) as exc:
        print(f"refused: {exc}", file=sys.stderr)
        sys.exit(2)
    print("ran")
    """
)

CRASHES = [
    ("simulate(controller=AtRate(1e-300), duration=0.1)", "controller.rate: must be a finite number within"),
    ("simulate(controller=AtRate(1e-16), duration=0.1)", "controller.rate: must be a finite number within"),
    ("simulate(controller=AtRate(0.0), duration=0.1)", "controller.rate: must be a finite number within"),
    ("simulate(controller=AtRate(float('nan')), duration=0.1)", "controller.rate: must be a finite number"),
    ("simulate(controller=AtRate(-1.0), duration=0.1)", "controller.rate: must be a finite number within"),
    ("bypass('per_ctrl', 0)", "setup out of range (per_ctrl or n_sub < 1"),
    ("bypass('per_ctrl', -(2**62))", "setup out of range"),
    ("bypass('n_sub', 0)", "setup out of range"),
    ("bypass('h_s', float('nan'))", "setup out of range"),
]


@pytest.mark.parametrize(("call", "message"), CRASHES, ids=[c for c, _ in CRASHES])
def test_a_crash_class_is_a_refusal_in_its_own_process(call, message):
    done = subprocess.run([sys.executable, "-c", CHILD, call], capture_output=True, text=True, timeout=120, cwd="/")
    assert done.returncode == 2, f"return code {done.returncode} (negative: killed by a signal)\n{done.stderr}"
    assert message in done.stderr and "Traceback" not in done.stderr
