"""The replay as a video for slides: a matplotlib 3D drawing per frame, written as MP4 (ffmpeg) or GIF (Pillow).

MP4 needs an ffmpeg: the one ``imageio-ffmpeg`` ships (``pip install
imageio-ffmpeg``) or one on the PATH; GIF needs only matplotlib's Pillow.
The drawing is simpler than the HTML page's (edges and rods, no lighting):
the same poses, the surface, the contact force and F_d.
"""

from __future__ import annotations

import shutil
from itertools import product
from pathlib import Path
from typing import Any

import numpy as np

from spacemanip.view.replay.scene import body_poses, body_shapes, contact_force_on_robot

__all__ = ["ffmpeg_executable", "write_video"]

NEWTON = 0.1  # m of arrow per N, as on the HTML page


def ffmpeg_executable() -> str | None:
    """The ffmpeg binary: imageio-ffmpeg's when installed, else one on the PATH, else None."""
    try:
        import imageio_ffmpeg

        return imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError):
        return shutil.which("ffmpeg")


def _box_edges(size: list[float]) -> list[tuple[np.ndarray, np.ndarray]]:
    half = np.asarray(size) / 2
    corners = [np.array(c) * half for c in product((-1, 1), repeat=3)]
    return [(a, b) for i, a in enumerate(corners) for b in corners[i + 1 :] if np.count_nonzero(a != b) == 1]


def write_video(result: Any, path: str | Path, fps: float = 15.0, speed: float = 1.0, dpi: int = 100) -> Path:
    """Write the run as a video: ``.mp4`` (ffmpeg) or ``.gif``; return the path.

    Parameters
    ----------
    result
        A run (:class:`spacemanip.Result`).
    path
        The file to write; its suffix picks the format.
    fps
        Frames per second of the video.
    speed
        Simulated seconds per second of video.
    dpi
        Resolution of the frames (8 × 4.5 inches).
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib import animation

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".mp4", ".gif"):
        raise ValueError(f"video: {path.name} must end in .mp4 or .gif")
    if not (np.isfinite(fps) and 1 <= fps <= 60) or not (np.isfinite(speed) and speed > 0):
        raise ValueError(f"video: fps must be within 1–60 and speed > 0, got {fps} and {speed}")
    if suffix == ".mp4":
        exe = ffmpeg_executable()
        if exe is None:
            raise ValueError("video: .mp4 needs ffmpeg (pip install imageio-ffmpeg), or ask for a .gif")
        matplotlib.rcParams["animation.ffmpeg_path"] = exe
        writer = animation.FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])
    else:
        writer = animation.PillowWriter(fps=fps)

    s, p = result.scenario, result.scenario.params
    t = result.t
    times = np.arange(0.0, t[-1] + 1e-9, speed / fps)
    keep = np.minimum(np.searchsorted(t, times), len(t) - 1)
    poses = body_poses(p, result.q[keep])
    force = contact_force_on_robot(result)[keep]
    shapes = body_shapes(p)
    foot = poses["foot"][0]
    normal, fall, lateral = s.surface.normal, s.surface.fall_line, s.surface.lateral
    centre = foot[0] - normal * ((foot[0] - [0.0, 0.0, s.surface.height]) @ normal)
    ring = np.linspace(0, 2 * np.pi, 33)
    sole = p.end_effector.foot_half_length * np.stack([np.cos(ring), np.sin(ring), 0 * ring], axis=1)

    fig = plt.figure(figsize=(8, 4.5))
    ax = fig.add_subplot(projection="3d")
    span = 2.2
    phases = list(map(str, result.phase[keep]))

    def draw(i: int) -> None:
        ax.cla()
        ax.set_box_aspect((1, 1, 1))
        ax.view_init(elev=12, azim=-70)
        mid = 0.5 * (poses["main_body"][0][i] + foot[i])
        for axis, c in zip("xyz", mid):
            getattr(ax, f"set_{axis}lim")(c - span / 2, c + span / 2)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        u, v = np.meshgrid(np.linspace(-span, span, 8), np.linspace(-span, span, 8))
        plane = centre[:, None, None] + fall[:, None, None] * u + lateral[:, None, None] * v
        ax.plot_wireframe(*plane, color="#8d7b66", lw=0.5)
        r0, R0 = poses["main_body"][0][i], poses["main_body"][1][i]
        for a, b in _box_edges(shapes["main_body"]["size"]):
            ax.plot(*np.stack([r0 + R0 @ a, r0 + R0 @ b]).T, color="#c9a227", lw=1.5)
        chain = [poses["rotary_joint"][0][i], poses["link2"][0][i], poses["hinge"][0][i], foot[i]]
        ax.plot(*np.stack(chain).T, color="#5b8def", lw=4, marker="o", ms=3)
        rim = foot[i] + sole @ poses["foot"][1][i].T
        ax.plot(*rim.T, color="#3d3d3d", lw=1.5)
        f = force[i] * NEWTON
        if np.linalg.norm(f) > 1e-4:
            ax.quiver(*foot[i], *f, color="#ff3b3b", lw=2)
        if phases[i] == "push":
            ax.quiver(*foot[i], *(normal * s.desired_force * NEWTON), color="#2ca02c", lw=1, alpha=0.6)
        push = result.force[keep[i], 0]
        ax.set_title(f"t = {times[i]:5.2f} s   {phases[i]}   normal force {push:.2f} N", fontsize=10)

    anim = animation.FuncAnimation(fig, draw, frames=len(keep))
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    try:
        anim.save(str(tmp), writer=writer, dpi=dpi)
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)
        plt.close(fig)
    return path
