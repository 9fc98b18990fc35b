"""The 3D replay: its geometry against Table 1 and the generated kinematics, and the page in a real browser.

The browser test opens the written page in headless Chromium (Debian's
``chromium``, which ``.ci/run`` installs), takes screenshots at two times with
the robot shown and hidden, and reads from the pixels that the robot is drawn
and that it moved; the page's own error handlers write any error into its
DOM, which the test reads back.  Without Chromium the test is skipped, unless
``SPACEMANIP_REQUIRE_BROWSER=1`` (CI) makes that a failure.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess

import numpy as np
import pytest

import spacemanip
from spacemanip.cli import main
from spacemanip.config.robot import Robot
from spacemanip.view.replay import body_poses, body_shapes, scene_data, write_replay
from spacemanip.view.replay.scene import solid_from_inertia

WIDTH, HEIGHT, PANEL = 1280, 720, 330  # the window, and the side panel's width on its right


@pytest.fixture(scope="module")
def run():
    return spacemanip.simulate()


def _inertia_of(shape: dict, mass: float) -> np.ndarray:
    """The principal moments of a uniform box or cylinder, kg m² (textbook formulas, independent of the fit)."""
    if shape["kind"] == "box":
        a, b, c = shape["size"]
        return mass / 12 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    r, h = shape["radius"], shape["length"]
    moments = np.full(3, mass * (3 * r * r + h * h) / 12)
    moments[shape["axis"]] = mass * r * r / 2
    return moments


def test_the_bodies_are_the_solids_of_their_table_1_inertias(run):
    p = run.scenario.params
    shapes = body_shapes(p)
    assert shapes["main_body"]["kind"] == "box" and shapes["link2"]["kind"] == "cylinder"
    for name, shape in shapes.items():
        body = getattr(p, name)
        np.testing.assert_allclose(_inertia_of(shape, body.mass), body.inertia, rtol=0.02)
    # the paper's sizes as the parameter file states them: box 1.056 × 1.946 × 1.124 m, rod r 0.054 m × 0.364 m
    np.testing.assert_allclose(shapes["main_body"]["size"], p.main_body.size, atol=1e-3)
    assert shapes["link2"]["radius"] == pytest.approx(0.054, abs=5e-4)
    assert shapes["link2"]["length"] == pytest.approx(0.364, abs=5e-4)
    heavier = solid_from_inertia(2 * p.main_body.mass, tuple(p.main_body.inertia))  # a changed mass property shows
    np.testing.assert_allclose(np.asarray(heavier["size"]) * np.sqrt(2), shapes["main_body"]["size"], rtol=1e-12)


def test_the_replay_kinematics_agree_with_the_generated_model(run):
    """The page's poses, from the chain of Section 2 in numpy, against the generated ``ee_pose`` (round-off)."""
    poses = body_poses(run.scenario.params, run.q)
    position, rotation = Robot(run.scenario.params).ee_pose(run.q)
    np.testing.assert_allclose(poses["foot"][0], position, atol=1e-12)
    np.testing.assert_allclose(poses["foot"][1], rotation, atol=1e-12)
    np.testing.assert_allclose(poses["main_body"][0], run.base_position, atol=0)


def test_a_gimbal_foot_is_drawn_with_its_roll():
    """The flight preset's gimbal on a slope across the arm: the foot turned by both hinges, the ring by one."""
    s = spacemanip.Scenario.flight(**{"surface.inclination_deg": 15.0, "surface.azimuth_deg": 90.0})
    r = spacemanip.simulate(s, duration=3.0)
    v = Robot(s.params).variant
    assert abs(np.degrees(r.q[-1, v.q_index("psi")])) > 5.0  # the roll hinge has turned: the test can tell
    poses = body_poses(s.params, r.q)
    position, rotation = Robot(s.params).ee_pose(r.q)
    np.testing.assert_allclose(poses["foot"][0], position, atol=1e-12)
    np.testing.assert_allclose(poses["foot"][1], rotation, atol=1e-12)
    ring, foot = poses["hinge"][1][-1], poses["foot"][1][-1]
    # The ring and the foot share the roll axis (the foot's x); between them, the roll angle.
    np.testing.assert_allclose(ring[:, 0], foot[:, 0], atol=1e-12)
    assert np.degrees(np.arccos(np.clip(ring[:, 2] @ foot[:, 2], -1, 1))) == pytest.approx(
        abs(np.degrees(r.q[-1, v.q_index("psi")])), abs=1e-9
    )
    assert scene_data(r)["joint_axes"]["roll"] == [1.0, 0.0, 0.0]
    title = scene_data(r)["title"]
    assert title.startswith("gimbal foot (pitch and roll hinges), compliant contact, flight preset with "), title
    assert "surface.azimuth_deg" in title and "surface.inclination_deg" in title  # what was changed, named


def test_the_panel_gives_each_value_its_unit_and_the_header_names_the_configuration(run):
    data = scene_data(run)
    assert data["title"].startswith("single-hinge foot, compliant contact, paper preset: 10° slope"), data["title"]
    rows = dict(data["panel"])
    assert rows["settling time"] == f"{run.metrics['settling_time']:.4g} s"
    assert rows["max attitude error"] == f"{run.metrics['max_attitude_error_deg']:.4g} deg"
    assert rows["overshoot"] == f"{run.metrics['overshoot']:.4g} × F_d"
    for name, value in data["panel"]:
        number, _, unit = value.partition(" ")
        float(number)
        assert unit, f"{name}: {value!r} has no unit"


def test_the_scene_carries_the_run(run):
    data = scene_data(run)
    frames = data["frames"]
    assert 25 * run.t[-1] <= len(frames["t"]) <= 30 * run.t[-1] + 2  # up to 30 frames per simulated second
    assert frames["t"][-1] == pytest.approx(run.t[-1])
    k = int(np.argmax(run.force[:, 0]))
    kept = int(np.argmin(np.abs(np.asarray(frames["t"]) - run.t[k])))
    sample = np.searchsorted(run.t, frames["t"][kept])
    np.testing.assert_allclose(frames["normal"][kept], run.force[sample, 0], atol=1e-4)
    # the force drawn is the saved push turned back into the surface's force on the foot: its normal part is the push
    assert np.dot(frames["force"][kept], run.scenario.surface.normal) == pytest.approx(frames["normal"][kept], abs=1e-3)
    assert [e["kind"] for e in data["events"]] == [e.kind for e in run.events]
    assert data["verdict"]["passed"] is True and data["verdict"]["checks"] == run.verdict.as_dict()
    assert set(data["phases"]) == {"approach", "push", "release", "retract"}


def _chromium() -> str:
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        if os.environ.get("SPACEMANIP_REQUIRE_BROWSER") == "1":
            pytest.fail("chromium is not installed (.ci/run installs Debian's chromium)")
        pytest.skip("no chromium on this machine")
    return exe


def _browse(page, hash_: str, tmp_path, screenshot: str | None = None) -> str:
    """Open ``page#hash_`` headless; a screenshot to ``tmp_path/screenshot``, or the DOM as text."""
    command = [
        _chromium(),
        "--headless",
        "--no-sandbox",
        "--disable-background-networking",
        "--enable-unsafe-swiftshader",  # WebGL in software: a machine with no GPU draws the same picture
        "--use-angle=swiftshader",
        f"--window-size={WIDTH},{HEIGHT}",
        "--virtual-time-budget=4000",
        f"--user-data-dir={tmp_path / 'profile'}",
        f"--screenshot={tmp_path / screenshot}" if screenshot else "--dump-dom",
        f"{page.as_uri()}#{hash_}",
    ]
    out = subprocess.run(command, capture_output=True, text=True, timeout=90)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "Uncaught" not in out.stderr, out.stderr[-2000:]
    return out.stdout


def _picture(tmp_path, name: str) -> np.ndarray:
    """The 3D view's pixels (the side panel and the controls under the view cut off), as int RGB."""
    import matplotlib.image

    rgb = matplotlib.image.imread(tmp_path / name)[..., :3]
    return (255 * rgb[: HEIGHT - 80, : WIDTH - PANEL]).astype(int)


def test_the_page_draws_the_robot_moving_in_a_real_browser(run, tmp_path):
    page = write_replay(run, tmp_path / "replay.html")
    html = page.read_text(encoding="utf-8")
    assert "<script src" not in html and '"https://' not in html  # nothing is fetched: all of it is inline

    dom = _browse(page, "t=6.9&follow=0", tmp_path)
    state = re.search(r'<div id="status" data-state="(\w+)"[^>]*>([^<]*)', dom)
    assert state is not None and state.group(1) == "ready", state.group(2) if state else dom[-2000:]
    shown = re.search(r"<title>replay t=([0-9.]+) ready</title>", dom)
    assert shown is not None, re.search(r"<title>.*?</title>", dom)
    assert 6.9 - 1 / 30 <= float(shown.group(1)) <= 6.9  # the frame at or before the time asked (30 per second)

    shots = {}
    for t in (0.2, 6.9):
        for robot in (1, 0):
            name = f"t{t}_robot{robot}.png"
            _browse(page, f"t={t}&follow=0&camera=whole&robot={robot}", tmp_path, name)
            shots[t, robot] = _picture(tmp_path, name)
    # The robot is what differs between the picture with it and the one without it, at the same instant.
    silhouettes = {t: np.abs(shots[t, 1] - shots[t, 0]).sum(axis=2) > 30 for t in (0.2, 6.9)}
    for t, mask in silhouettes.items():
        assert mask.mean() > 0.05, f"t = {t} s: the robot covers {mask.mean():.1%} of the view"
    # It moved: the base recoils by 0.14 m over the run (camera fixed where the run starts).
    moved = silhouettes[0.2] ^ silhouettes[6.9]
    assert moved.mean() > 0.005, f"only {moved.mean():.2%} of the view changed between 0.2 s and 6.9 s"
    rows = [np.nonzero(m.any(axis=1))[0] for m in silhouettes.values()]
    drift = run.base_position[np.searchsorted(run.t, 6.9)] - run.base_position[np.searchsorted(run.t, 0.2)]
    assert drift[2] > 0.05  # the base went up (away from the surface) ...
    assert rows[1][0] < rows[0][0]  # ... so the top of its silhouette is higher in the picture


def test_the_whole_robots_view_shows_the_arm(run, tmp_path):
    """The arm hangs under the main body: the whole robot's view must show it, not the body in front of it."""
    page = write_replay(run, tmp_path / "replay.html")
    shots = {}
    for arm in (1, 0):
        name = f"arm{arm}.png"
        _browse(page, f"t=3&follow=0&camera=whole&arm={arm}", tmp_path, name)
        shots[arm] = _picture(tmp_path, name)
    arm = np.abs(shots[1] - shots[0]).sum(axis=2) > 30
    # Measured: the arm is 0.23 % of the view through the see-through body, 0.0007 % behind an opaque one.
    assert arm.mean() > 0.001, f"the arm covers {arm.mean():.4%} of the whole robot's view"


def test_animate_on_the_command_line_writes_the_page_and_refuses_what_is_not_a_run(run, tmp_path, capsys):
    folder = tmp_path / "run"
    run.save(folder)
    assert main(["animate", str(folder)]) == 0
    html = (folder / "replay.html").read_text(encoding="utf-8")
    data = json.loads(re.search(r'<script id="scene-data" type="application/json">(.*?)</script>', html, re.S).group(1))
    assert data["verdict"]["passed"] is True
    run.save(folder)  # a run's folder with its replay in it can be saved over
    assert main(["animate", str(tmp_path / "nothing")]) == 2
    assert main(["animate", str(folder), "--out", str(tmp_path / "replay.txt")]) == 2
    err = capsys.readouterr().err
    assert "not a run's folder" in err and "must end in .html" in err
    assert not (tmp_path / "replay.txt").exists()


def test_the_video_is_written_as_a_gif(run, tmp_path):
    from PIL import Image

    short = spacemanip.simulate(duration=1.0)
    path = short.animate(tmp_path / "replay.gif")
    with Image.open(path) as gif:
        assert gif.n_frames == 16  # 0 s to 1 s at 15 frames per second, both ends
    with pytest.raises(ValueError, match=r"\.html, \.mp4 or \.gif"):
        short.animate(tmp_path / "replay.avi")
