"""The failure contract's second pass at the command line: `simulate`, `tune` and `hil` in all its modes.

Each row is (arguments, exit code, what stderr must say); every row also asserts one line on stderr, no
traceback, and that no file appeared in the scratch folder (the working directory) nor changed there.
Paths: ``{tmp}`` the scratch folder, ``{fifo}`` a FIFO, ``{big}`` a 2 MiB file, ``{deep}`` a TOML file nested
past the parser's recursion, ``{long}`` a name longer than the file system's 255 bytes, ``{link}`` a symbolic
link to a folder, ``{dangling}`` a link to nothing, ``{busy}`` a UDP port another socket holds, ``{closed}`` one
nobody serves, ``{far}`` a config with ``surface.height`` 1e12 m, ``{hot}`` a gains file with ``normal_kp``
1e300.
"""

from __future__ import annotations

import os
import socket
from pathlib import Path

import pytest

from spacemanip.cli import main

HUGE = "1" + "0" * 400  # a whole number no float holds

CLI = [
    # files that are not regular files, or too large, or too deep
    (["simulate", "--config", "{fifo}"], 2, "{fifo}: not a regular file (a FIFO, a device or a socket)"),
    (["simulate", "--gains", "{fifo}"], 2, "{fifo}: not a regular file"),
    (["simulate", "--config", "/dev/zero"], 2, "/dev/zero: not a regular file"),
    (["simulate", "--gains", "/dev/zero"], 2, "/dev/zero: not a regular file"),
    (["simulate", "--config", "/dev/null"], 2, "/dev/null: not a regular file"),
    (["simulate", "--config", "{big}"], 2, "larger than a TOML file of settings can be (1048576 bytes)"),
    (["simulate", "--gains", "{big}"], 2, "larger than a TOML file of settings can be"),
    (["simulate", "--config", "{long}"], 2, "cannot be read (File name too long)"),
    (["simulate", "--config", "{deep}"], 2, "not valid TOML"),
    (["tune", "--config", "{fifo}"], 2, "not a regular file"),
    (["tune", "--gains", "/dev/zero"], 2, "/dev/zero: not a regular file"),
    (["tune", "--config", "{big}"], 2, "larger than a TOML file"),
    (["hil", "--config", "{fifo}"], 2, "not a regular file"),
    (["hil", "--plant-only", "--gains", "/dev/zero"], 2, "/dev/zero: not a regular file"),
    (["hil", "--connect", "9", "--config", "{big}"], 2, "larger than a TOML file"),
    # where the results go: a link is refused (not replaced), a name too long is named
    (["simulate", "--out", "{link}"], 2, "--out: {link} is a symbolic link"),
    (["simulate", "--out", "{dangling}"], 2, "--out: {dangling} is a symbolic link"),
    (["hil", "--out", "{link}"], 2, "is a symbolic link"),
    (["hil", "--plant-only", "--out", "{link}"], 2, "is a symbolic link"),
    (["simulate", "--out", "{long}"], 2, "--out: the folder's name is 300 bytes, longer than 223"),
    (["hil", "--out", "{long}"], 2, "the folder's name is 300 bytes"),
    # physical bounds (data/bounds.toml), each naming the key, the bound and its reason
    (["simulate", "--set", "surface.height=1e12"], 2, "surface.height: must be within [-1000, 1000] m (the plane's"),
    (["simulate", "--set", "rates.attitude=1e-300"], 2, "rates.attitude: must be within [0.1, 10000] Hz"),
    (["simulate", "--set", "rates.force_sensor=1e9"], 2, "rates.force_sensor: must be within [100, 10000] Hz"),
    (["simulate", "--set", "main_body.mass=1e7"], 2, "main_body.mass: must be within [10, 1e+06] kg"),
    (["simulate", "--set", "main_body.inertia=[1e9, 1e9, 1e9]"], 2, "main_body.inertia[0]: must be within"),
    (["simulate", "--set", "main_body.size=[1, 1, 500]"], 2, "main_body.size[2]: must be within [0.05, 100] m"),
    (["simulate", "--set", "main_body.torque_limit=1e-9"], 2, "main_body.torque_limit: must be within"),
    (["simulate", "--set", "link1.com=[10, 0, 0]"], 2, "link1.com[0]: must be within [-5, 5] m"),
    (["simulate", "--set", "link1.stop_stiffness=1e12"], 2, "link1.stop_stiffness: must be within [1, 1e+07]"),
    (["simulate", "--set", "link2.stroke=[0, 10]"], 2, "link2.stroke[1]: must be within [-5, 5] m"),
    (["simulate", "--set", "link2.force_limit=1e9"], 2, "link2.force_limit: must be within [0.01, 10000] N"),
    (["simulate", "--set", "link2.stop_speed=1e6"], 2, "link2.stop_speed: must be within [0.0001, 10] m/s"),
    (["simulate", "--set", "end_effector.mass=1e-300"], 2, "end_effector.mass: must be within [0.001, 100] kg"),
    (["simulate", "--set", "end_effector.foot_half_length=5"], 2, "end_effector.foot_half_length: must be within"),
    (["simulate", "--set", "end_effector.sole_compliance=1"], 2, "end_effector.sole_compliance: must be within"),
    (["simulate", "--set", "compliance.stiffness=1e6"], 2, "compliance.stiffness: must be within [0, 10000]"),
    (["simulate", "--set", "compliance.damping=1e9"], 2, "compliance.damping: must be within"),
    (["simulate", "--set", "compliance.stop_give_deg=90"], 2, "compliance.stop_give_deg: must be within"),
    (["simulate", "--set", "initial_gap=1e3"], 2, "initial_gap: must be within [0.0001, 10] m"),
    (["simulate", "--set", "surface.friction=5"], 2, "surface.friction: must be within [0, 2]"),
    (["simulate", "--set", "surface.tangential_stiffness_ratio=1e6"], 2, "tangential_stiffness_ratio: must be"),
    (["simulate", "--set", "surface.reference_speed=100"], 2, "surface.reference_speed: must be within"),
    (["simulate", "--set", "surface.azimuth_deg=1e9"], 2, "surface.azimuth_deg: must be within [-360, 360] deg"),
    (["simulate", "--set", "sensor.force_noise=1e3"], 2, "sensor.force_noise: must be within [0, 10] N"),
    (["simulate", "--set", "sensor.force_bias=[1e6, 0, 0]"], 2, "sensor.force_bias[0]: must be within"),
    (["simulate", "--set", "sensor.noise_seed=-1"], 2, "sensor.noise_seed: expected a whole number in [0, 2^63)"),
    (["simulate", "--set", "release_duration=1e9"], 2, "release_duration: must be within"),
    (["simulate", "--set", "after_release=1e9"], 2, "after_release: must be within [0, 100000] s"),
    (["simulate", "--set", "push_duration=1e9"], 2, "push_duration: must be within [0.001, 100000] s"),
    (["simulate", "--set", "touchdown_force=1e-9"], 2, "touchdown_force: must be within"),
    (["simulate", "--set", "approach_azimuth_deg=7200"], 2, "approach_azimuth_deg: must be within"),
    (["simulate", "--config", "{far}"], 2, "surface.height: must be within [-1000, 1000] m"),
    (["tune", "--config", "{far}"], 2, "surface.height: must be within [-1000, 1000] m"),
    (["hil", "--set", "surface.height=1e12"], 2, "surface.height: must be within"),
    (["hil", "--plant-only", "--set", "rates.attitude=1e-300"], 2, "rates.attitude: must be within"),
    # numbers that overflow a float
    (["simulate", "--set", "main_body.mass=1e999"], 2, "main_body.mass: must be finite, got inf"),
    (["simulate", "--set", f"main_body.mass={HUGE}"], 2, "main_body.mass: must be finite, got a whole number of 401"),
    (["simulate", "--set", "desired_force=-1e999"], 2, "desired_force: must be finite"),
    (["simulate", "--set", f"surface.stiffness={HUGE}"], 2, "surface.stiffness: must be finite"),
    (["simulate", "--set", f"sensor.noise_seed={HUGE}"], 2, "sensor.noise_seed: expected a whole number"),
    (["simulate", "--duration", "1e999"], 2, "--duration: must be a finite number > 0 s"),
    (["tune", "--stiffness", "1e999:1e999"], 2, "--stiffness: expected 0 < low <= high"),
    (["hil", "--latency-ms", "1e999"], 2, "--latency-ms: acts with --plant-only only"),
    # gains: bounds, named
    (["simulate", "--gains", "{hot}"], 2, "force.normal_kp: must be within [0, 100] N/N"),
    (["tune", "--gains", "{hot}"], 2, "force.normal_kp: must be within [0, 100] N/N"),
    (["hil", "--plant-only", "--gains", "{hot}"], 2, "force.normal_kp: must be within"),
    # hil's own options: ports, latency, the wait, one mode at a time
    (["hil", "--plant-only", "--port", "70000"], 2, "--port: a UDP port is a whole number from 0 (any free one)"),
    (["hil", "--plant-only", "--port", "-1"], 2, "--port: a UDP port is a whole number"),
    (["hil", "--connect", "0"], 2, "--connect: a UDP port is a whole number from 1 to 65535, got 0"),
    (["hil", "--connect", "65536"], 2, "--connect: a UDP port is a whole number from 1 to 65535, got 65536"),
    (["hil", "--plant-only", "--latency-ms", "inf"], 2, "--latency-ms: must be within [0, 1000] ms, got inf"),
    (["hil", "--plant-only", "--latency-ms", "nan"], 2, "--latency-ms: must be within [0, 1000] ms, got nan"),
    (["hil", "--plant-only", "--latency-ms", "-1"], 2, "--latency-ms: must be within"),
    (["hil", "--plant-only", "--latency-ms", "1e308"], 2, "--latency-ms: must be within"),
    (["hil", "--plant-only", "--latency-ms", "0.5"], 2, "latency: must be a whole number of 1 ms samples"),
    (["hil", "--connect", "5000", "--plant-only"], 2, "--connect and --plant-only: one process is the plant"),
    (["hil", "--connect", "5000", "--wait", "0"], 2, "--wait: must be within (0, 3600] s, got 0.0"),
    (["hil", "--plant-only", "--wait", "nan"], 2, "--wait: must be within (0, 3600] s, got nan"),
    (["hil", "--plant-only", "--port", "{busy}"], 2, "--port {busy}: cannot serve on udp://127.0.0.1:{busy}"),
    (["hil", "--connect", "{closed}", "--wait", "0.5"], 2, "--connect {closed}: no answer from a plant on"),
    (["hil", "--plant-only", "--wait", "0.3"], 2, "no controller said HELLO within 0.3 s"),
]


@pytest.fixture
def places(tmp_path):
    os.mkfifo(tmp_path / "fifo.toml")
    (tmp_path / "big.toml").write_bytes(b"# padding\n" * (2 << 17))
    (tmp_path / "deep.toml").write_text("a = " + "[" * 5000 + "]" * 5000 + "\n")
    (tmp_path / "target").mkdir()
    (tmp_path / "link").symlink_to(tmp_path / "target")
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere")
    (tmp_path / "far.toml").write_text("[surface]\nheight = 1e12\n")
    (tmp_path / "hot.toml").write_text("[force]\nnormal_kp = 1e300\n")
    busy = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    busy.bind(("127.0.0.1", 0))
    closed = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    closed.bind(("127.0.0.1", 0))
    closed_port = closed.getsockname()[1]
    closed.close()  # nobody serves it now: the controller's HELLO meets an ICMP "port unreachable"
    yield {
        "tmp": str(tmp_path),
        "fifo": str(tmp_path / "fifo.toml"),
        "big": str(tmp_path / "big.toml"),
        "deep": str(tmp_path / "deep.toml"),
        "long": str(tmp_path / ("x" * 300)),
        "link": str(tmp_path / "link"),
        "dangling": str(tmp_path / "dangling"),
        "far": str(tmp_path / "far.toml"),
        "hot": str(tmp_path / "hot.toml"),
        "busy": str(busy.getsockname()[1]),
        "closed": str(closed_port),
    }
    busy.close()


def _tree(root: Path) -> list[tuple[str, int, bool]]:
    """Every name under ``root`` (links not followed) with its size and whether it is a link."""
    out = []
    for dirpath, dirs, files in os.walk(root):
        for name in sorted(dirs + files):
            p = Path(dirpath) / name
            out.append((str(p.relative_to(root)), p.lstat().st_size if not p.is_dir() else 0, p.is_symlink()))
    return sorted(out)


@pytest.mark.parametrize(("args", "code", "message"), CLI, ids=[" ".join(a)[:70] for a, _, _ in CLI])
def test_every_entry_point_refuses_in_one_line_and_writes_nothing(args, code, message, places, capsys, monkeypatch):
    root = Path(places["tmp"])
    before = _tree(root)
    monkeypatch.chdir(root)
    args = [a.format(**places) for a in args]
    if args[0] in ("simulate", "hil"):
        args.append("--quiet")
    assert main(args) == code
    err = capsys.readouterr().err
    assert message.format(**places) in err, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert _tree(root) == before  # nothing appeared, nothing replaced (a link stays a link)
    assert os.readlink(places["link"]) == str(root / "target")


def test_an_internal_error_is_named_a_bug_in_one_line_with_exit_3(monkeypatch, capsys):
    """The last-resort guard: a bug (here a KeyError planted in the scenario's loader) is not passed off as the
    user's input error (exit 2) nor shown as a traceback; SPACEMANIP_TRACEBACK=1 shows it."""
    import spacemanip.config.scenario

    def broken(*args, **kwargs):
        raise KeyError("planted")

    monkeypatch.setattr(spacemanip.config.scenario.Scenario, "from_settings", classmethod(broken))
    assert main(["simulate", "--quiet"]) == 3
    err = capsys.readouterr().err
    assert "internal error (KeyError: 'planted'): a bug of spacemanip's" in err and "Traceback" not in err
    monkeypatch.setenv("SPACEMANIP_TRACEBACK", "1")
    with pytest.raises(KeyError, match="planted"):
        main(["simulate", "--quiet"])
