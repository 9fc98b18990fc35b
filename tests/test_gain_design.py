"""The linear force loop (exact linearization by AD) against the nonlinear closed loop, and its margins."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from spacemanip.config.scenario import Scenario
from spacemanip.gain_design.linearization import linearize, operating_point
from spacemanip.gain_design.loops import force_loop, margins, paper_force_plant, state_space
from spacemanip.model.layout import CONTROL_LAYOUT, offsets
from spacemanip.run.control import PaperController, load_gains
from spacemanip.run.simulation import simulate

STEP_AT = 3.0  # s after touchdown: the foot is flat and the push settled
W_MIN = 2 * math.pi / 5.0  # below this the 5 s push is over
DRIFT = 0.02  # 1/s: slower modes are the free base receding


@pytest.fixture(scope="module")
def setting():
    s = Scenario.paper()
    g = load_gains()
    op = operating_point(s, g, after_touchdown=STEP_AT)
    P = state_space(linearize(op)["force"])
    return s, g, P


def _step_metrics(t, y):
    """Overshoot (fraction of the step) and 5 % settling time of a unit-normalized response."""
    out = np.abs(y - 1.0) > 0.05
    return float(y.max() - 1.0), float(t[out].max()) if out.any() else 0.0


class StepController(PaperController):
    """The paper's controller with F_d stepped by ``df`` at ``STEP_AT`` s into the push (its control vector's)."""

    df = 0.3

    def reset(self, robot, scenario, q0):
        super().reset(robot, scenario, q0)
        self._stepped = False

    def update(self, t, m):
        td = self.touchdown_time
        if not self._stepped and td is not None and t - td >= STEP_AT and self.phase == "push":
            self._control[offsets(CONTROL_LAYOUT)["desired_force"]] += self.df
            self._stepped = True
        return super().update(t, m)


def test_linear_force_step_predicts_the_nonlinear_one(setting):
    """A fast, underdamped PI (Kp 0.05, Ki 150): overshoot and settling time agree within 20 %."""
    import control as ct

    s, g, P = setting
    g = replace(g, normal_kp=0.05, normal_ki=150.0)
    r = simulate(s, controller=StepController(gains=g), duration=0.5 + STEP_AT + 0.5)
    td = r.metrics["touchdown_time"]
    after = r.t >= td + STEP_AT - 1e-9
    t = r.t[after] - r.t[after][0]
    y = (r.force[after, 0] - r.force[after, 0][0]) / StepController.df
    os_nl, ts_nl = _step_metrics(t, y)
    T = ct.feedback(force_loop(P, g), 1)
    k = np.arange(500)
    y_lin = np.squeeze(ct.forced_response(T, T=k * T.dt, U=np.ones(k.size)).outputs)
    os_lin, ts_lin = _step_metrics(k * T.dt, y_lin)
    assert os_lin > 0.05  # a response with a real overshoot to compare
    assert os_nl == pytest.approx(os_lin, rel=0.2)
    assert ts_nl == pytest.approx(ts_lin, rel=0.2)


def test_gain_margin_predicts_the_nonlinear_stability_limit(setting):
    """Force gains × 0.8 GM: the nonlinear loop stays quiet; × 1.25 GM: it oscillates into saturation."""
    s, g, P = setting
    m = margins(force_loop(P, g), W_MIN, DRIFT)
    factor = 10 ** (m.gm_db / 20)
    assert m.stable and 10.0 < m.gm_db < 60.0
    quiet = None
    for scale, expect_stable in ((0.8, True), (1.25, False)):
        gg = replace(g, normal_kp=g.normal_kp * factor * scale, normal_ki=g.normal_ki * factor * scale)
        assert margins(force_loop(P, gg), W_MIN, DRIFT).stable is expect_stable
        r = simulate(s, gains=gg, duration=0.5 + STEP_AT)
        jitter = float(np.abs(np.diff(r.commands[-200:, 4])).mean())  # f2 from one sample to the next
        if expect_stable:
            quiet = jitter
            assert jitter < 1e-3
        else:
            assert jitter > 1e3 * quiet and r.metrics["saturation_time"] > 0.0


def _sweep_margins(L, w_min):
    """An independent sweep: L(e^{jωT}) from the state-space matrices on a fine grid, crossings refined."""
    A, B, C, D, dt = L.A, L.B, L.C, L.D, L.dt
    n = A.shape[0]

    def L_at(w):
        zz = np.exp(1j * w * dt)
        return complex((C @ np.linalg.solve(zz * np.eye(n) - A, B) + D)[0, 0])

    w = np.logspace(np.log10(w_min), np.log10(np.pi / dt), 20000)
    vals = np.array([L_at(x) for x in w])
    mag = np.abs(vals)
    i = np.flatnonzero((mag[:-1] - 1) * (mag[1:] - 1) < 0)
    pms = []
    for j in i:
        lo, hi = w[j], w[j + 1]
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if (abs(L_at(lo)) - 1) * (abs(L_at(mid)) - 1) <= 0:
                hi = mid
            else:
                lo = mid
        pms.append((180.0 + np.degrees(np.angle(L_at(hi))), hi))
    imag = vals.imag
    k = np.flatnonzero((imag[:-1] * imag[1:] < 0) & (vals.real[:-1] < 0))
    gms = [-20 * np.log10(abs(vals[j].real)) for j in k]
    end = L_at(np.pi / dt)
    if end.real < 0:
        gms.append(-20 * np.log10(-end.real))
    return min(pms)[0], min(gms)


def test_margins_agree_with_an_independent_sweep(setting):
    _, g, P = setting
    L = force_loop(P, g)
    m = margins(L, W_MIN, DRIFT)
    pm, gm_db = _sweep_margins(L, W_MIN)
    assert m.pm_deg == pytest.approx(pm, abs=0.5)
    assert m.gm_db == pytest.approx(gm_db, abs=0.2)


def test_paper_force_model_margin_is_analytic():
    """Eq. (11) sampled, P = z⁻¹: at z = −1 the loop is −(Kp − Ki T/2), so GM = 1/(Kp − Ki T/2)."""
    g = load_gains()
    dt = 1e-3
    m = margins(force_loop(paper_force_plant(dt), g), W_MIN, DRIFT)
    assert m.gm_db == pytest.approx(-20 * math.log10(g.normal_kp - g.normal_ki * dt / 2), abs=1e-6)
    # Kp ≥ 1 is unstable: why the rigid contact needed Kp < 1.
    assert not margins(force_loop(paper_force_plant(dt), replace(g, normal_kp=1.05)), W_MIN, DRIFT).stable
