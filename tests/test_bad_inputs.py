"""Every row of docs/bad-inputs.md: the input, the one-line message (exit 2, the field named), nothing left behind.

Each case calls ``flexbase.cli.main`` in-process (``capfd`` also sees what C++ code writes to file descriptor 2);
none of them simulates anything.
"""

import os
import re
from pathlib import Path

import pytest

from flexbase.cli import main
from flexbase.files import MAX_INPUT_BYTES

PAPER = """# a user's scenario
robot = "paper-3r"
[initial]
q = [0.0, 0.5, 0.5]
[path]
type = "line"
displacement = [-1.0, 0.0]
duration = 9.0
"""
SWEEP = """# tiny sweep
robot = "paper-3r"
controllers = ["pinv-vs"]
[start]
x = [0.55, 0.75, 3]
y = [0.25, 0.35, 2]
[path]
directions = [[-1.0, 0.0]]
lengths = [0.3]
durations = [1.0]
"""
URDF_ROBOT = """urdf = "arm.urdf"
tip_frame = "tip"
task = "position-2d"
[[base]]
joint = "rail"
stiffness = 800.0
damping = 1.5
"""
MOUNT_ROBOT = """urdf = "arm.urdf"
tip_frame = "tip"
task = "position-2d"
[mount]
axes = ["x", "y"]
mass = 12.0
inertia = [0.3, 0.3, 0.5]
stiffness = [8000.0, 8000.0]
damping = [5.0, 5.0]
[lock]
finger = 0.02
"""
#: A prismatic finger on the last link (off the path to the tip: locked), limits 0.01 to 0.04 m.
FINGER = '<origin xyz="0.1 0 0"/><axis xyz="1 0 0"/><limit lower="0.01" upper="0.04" effort="10" velocity="5"/>'


def _link(name, mass=1.0, inertia=0.01):
    return (
        f'<link name="{name}"><inertial><origin xyz="0.1 0 0"/><mass value="{mass}"/><inertia ixx="{inertia}" ixy="0" '
        f'ixz="0" iyy="{inertia}" iyz="0" izz="{inertia}"/></inertial></link>'
    )


def _urdf(mass="1.0", inertia="0.01", limit='<limit lower="-3" upper="3" effort="10" velocity="5"/>',
          origin='xyz="0.4 0 0"', finger=None, extra=""):
    """A planar 3R arm on a rail, written here (not by flexbase): joint j2 at ``origin``, with ``finger`` the inside of
    a prismatic joint ``finger`` on link l3, and ``extra`` elements."""
    links = ['<link name="ground"/>', _link("sled", 5.0, 0.05)] + [_link(f"l{i}", 1.0, 0.01) for i in (1, 2)]
    links.append(_link("l3", mass, inertia))
    joints = ['<joint name="rail" type="prismatic"><parent link="ground"/><child link="sled"/><axis xyz="1 0 0"/>'
              f'{limit}</joint>']
    for i, (parent, xyz) in enumerate((("sled", 'xyz="0 0 0"'), ("l1", origin), ("l2", 'xyz="0.3 0 0"')), start=1):
        joints.append(f'<joint name="j{i}" type="revolute"><parent link="{parent}"/><child link="l{i}"/>'
                      f'<origin {xyz}/><axis xyz="0 0 1"/>{limit}</joint>')
    joints.append(
        '<joint name="tool" type="fixed"><parent link="l3"/><child link="tip"/><origin xyz="0.2 0 0"/></joint>'
    )
    if finger is not None:
        links.append(_link("finger_link", 0.1, 0.001))
        joints.append(f'<joint name="finger" type="prismatic"><parent link="l3"/><child link="finger_link"/>{finger}'
                      "</joint>")
    return f'<robot name="arm">{"".join(links)}<link name="tip"/>{"".join(joints)}{extra}</robot>'


def _robot_scenario(urdf: str, robot: str = URDF_ROBOT) -> dict:
    return {"arm.urdf": urdf, "robot.toml": robot, "s.toml": PAPER.replace('"paper-3r"', '"robot.toml"')
            .replace("[-1.0, 0.0]", "[-0.2, 0.0]")}


def _mounted(robot: str = MOUNT_ROBOT, finger: str = FINGER) -> dict:
    """The arm with a finger on a ``[mount]`` (the rail is an arm joint then), the finger locked."""
    return _robot_scenario(_urdf(finger=finger), robot)


def _symlink_loop(path: Path) -> None:
    path.symlink_to(path.with_name("loop-b"))
    path.with_name("loop-b").symlink_to(path)


def _sparse(size: int):
    def write(path: Path) -> None:
        with open(path, "wb") as fh:
            fh.truncate(size)

    return write


def _first_case(sweep_text: str) -> str:
    """The case id of the first case the sweep file ``sweep_text`` plans (its record: ``OUT/cases/<id>.json``)."""
    import tomllib

    from flexbase.analysis.sweep import plan, reachable, sweep_from_dict

    sweep = sweep_from_dict(tomllib.loads(sweep_text), "w")
    return next(iter(plan(sweep, reachable(sweep))))


CASE = _first_case(SWEEP)
BROKEN_CSV = (
    "t,xi_1,vb_1,ab_1,q_1,q_2,q_3,tip_x,tip_y,tip_des_x,tip_des_y\n0,0,0,0,0,0.5,0.5,0.7,0.3,0.7,0.3\n0.001,0,0,0"
)

#: A paper-3r log for flexbase identify: the arm and the base at rest (100 rows, 1 ms apart).
STILL_LOG = "t,xi_1,q_1,q_2,q_3,dq_1,dq_2,dq_3\n" + "".join(f"{i * 1e-3:.3f},0,0,0.5,0.5,0,0,0\n" for i in range(100))

#: (id, files to write: name -> text, bytes, a Path (a symbolic link to it) or a function making it at its path,
#: arguments ({tmp} is the folder), message pattern)
ROWS = [
    (
        "scenario-not-utf8",
        {"s.toml": PAPER.encode().replace(b"a user's", b"a user\xe9s")},
        ["run", "{tmp}/s.toml"],
        r"scenario: .*s\.toml is not UTF-8 text \(byte 0xe9 at offset 8\)",
    ),
    (
        "robot-not-utf8",
        {"robot.toml": b"# \xff\n" + URDF_ROBOT.encode(), "s.toml": PAPER.replace('"paper-3r"', '"robot.toml"')},
        ["run", "{tmp}/s.toml"],
        r"robot: .*robot\.toml is not UTF-8 text",
    ),
    (
        "sweep-not-utf8",
        {"w.toml": b"# \xfe\n" + SWEEP.encode()},
        ["sweep", "{tmp}/w.toml", "--out", "{tmp}/out"],
        r"sweep: .*w\.toml is not UTF-8 text",
    ),
    (
        "seed-negative",
        {"s.toml": PAPER + "[simulation]\nseed = -1\n"},
        ["run", "{tmp}/s.toml"],
        r"simulation\.seed: must be a whole number >= 0, got -1",
    ),
    (
        "robustness-seed-negative",
        {},
        ["robustness", "paper-fast", "--seed", "-5", "--out", "{tmp}/out"],
        r"--seed: must be a whole number >= 0, got -5",
    ),
    (
        "duration-1e308",
        {"s.toml": PAPER.replace("duration = 9.0", "duration = 1e308")},
        ["run", "{tmp}/s.toml"],
        r"path\.duration: must be at most 1e\+15 in magnitude \(SI units\), got 1e\+308",
    ),
    (
        "duration-option-1e9",
        {},
        ["run", "paper-fast", "--duration", "1e9"],
        r"control_rate: path\.duration \+ settle = 1e\+09 s at 1000 Hz is 1e\+12 control steps; allowed: at most "
        r"1e\+09",
    ),
    (
        "control-rate-1e9",
        {"s.toml": PAPER.replace("[initial]", "control_rate = 1e9\n[initial]")},
        ["run", "{tmp}/s.toml"],
        r"control_rate: .* is 1\.2e\+10 control steps; allowed: at most 1e\+09",
    ),
    (
        "memory-budget",
        {},
        ["run", "paper-fast", "--duration", "2000", "--max-memory", "100M"],
        # 2003001 samples x (values logged + 2 x CSV columns) x 8 bytes, about 1.1 GiB (Scenario.memory_estimate,
        # tested against what a run allocates in tests/test_result_folders.py)
        r"--max-memory: the run needs about 1\.[0-9]+ GiB \(2003001 control samples, 2003001 logged\), above the "
        r"budget of 0\.0977 GiB",
    ),
    ("max-memory-unreadable", {}, ["run", "paper-fast", "--max-memory", "lots"], r"--max-memory: cannot read 'lots'"),
    (
        "log-rate-not-a-divisor",
        {"s.toml": PAPER + "[simulation]\nlog_rate = 3.0\n"},
        ["run", "{tmp}/s.toml"],
        r"simulation\.log_rate: must be > 0 Hz, divide control_rate = 1000 Hz a whole number of times",
    ),
    (
        "substeps-huge",
        {"s.toml": PAPER + "[simulation]\nsubsteps = 1000000\n"},
        ["run", "{tmp}/s.toml"],
        r"simulation\.substeps: must be a whole number from 1 to 1000, got 1000000",
    ),
    (
        "q-nested",
        {"s.toml": PAPER.replace("q = [0.0, 0.5, 0.5]", "q = [[0], [0.5], [0.5]]")},
        ["run", "{tmp}/s.toml"],
        r"initial\.q: must be a flat list of 3 numbers, got a nested list of shape \(3, 1\)",
    ),
    (
        "q-bools",
        {"s.toml": PAPER.replace("q = [0.0, 0.5, 0.5]", "q = [true, false, true]")},
        ["run", "{tmp}/s.toml"],
        r"initial\.q: must be a number or a list of numbers, not true/false",
    ),
    (
        "q-string",
        {"s.toml": PAPER.replace("q = [0.0, 0.5, 0.5]", 'q = [0.0, "0.5", 0.5]')},
        ["run", "{tmp}/s.toml"],
        r"initial\.q: must be a number or a list of numbers, not text in quotes, got \[0\.0, '0\.5', 0\.5\]",
    ),
    (
        "xi-1e20",
        {"s.toml": PAPER.replace("[path]", "xi = [1e20]\n[path]")},
        ["run", "{tmp}/s.toml"],
        r"initial\.xi: must be at most 1e\+15 in magnitude \(SI units\), got \[1e\+20\]",
    ),
    ("out-in-sys", {}, ["run", "paper-fast", "--out", "/sys/flexbase-x"], r"--out: cannot create /sys/flexbase-x"),
    (
        "urdf-negative-inertia",
        _robot_scenario(_urdf(inertia="-0.01")),
        ["run", "{tmp}/s.toml"],
        r"urdf: the link moved by joint 'j3' has a negative principal moment of inertia",
    ),
    (
        "urdf-negative-mass",
        _robot_scenario(_urdf(mass="-1.0")),
        ["run", "{tmp}/s.toml"],
        r"urdf: the link moved by joint 'j3' has a negative mass",
    ),
    (
        "urdf-unparsable-value",
        _robot_scenario(_urdf(mass="heavy")),
        ["run", "{tmp}/s.toml"],
        r"urdf: link 'l3' <inertial> <mass> has value='heavy'; allowed: a finite number of magnitude at most 1e\+15",
    ),
    (
        "urdf-origin-two-numbers",
        _robot_scenario(_urdf(origin='xyz="0.4 0"')),
        ["run", "{tmp}/s.toml"],
        r"urdf: joint 'j2' <origin> has xyz='0\.4 0'; allowed: 3 finite numbers of magnitude at most 1e\+15 separated",
    ),
    (
        "urdf-origin-nan",
        _robot_scenario(_urdf(origin='xyz="0.4 0 0" rpy="0 nan 0"')),
        ["run", "{tmp}/s.toml"],
        r"urdf: joint 'j2' <origin> has rpy='0 nan 0'; allowed: 3 finite numbers",
    ),
    (
        "urdf-mass-1e308",
        _robot_scenario(_urdf(mass="1e308")),
        ["run", "{tmp}/s.toml"],
        r"urdf: link 'l3' <inertial> <mass> has value='1e308'; allowed: a finite number of magnitude at most 1e\+15",
    ),
    (
        "urdf-duplicate-link",
        _robot_scenario(_urdf(extra='<link name="l2"/>')),
        ["run", "{tmp}/s.toml"],
        r"urdf: link names \['l2'\] are used more than once; allowed: a name per link",
    ),
    (
        "urdf-links-in-a-loop",
        _robot_scenario(_urdf(extra='<link name="l9"/><joint name="j9" type="fixed"><parent link="l9"/>'
                                    '<child link="l9"/></joint>')),
        ["run", "{tmp}/s.toml"],
        r"urdf: links \['l9'\] are not connected to the root link 'ground'",
    ),
    (
        "urdf-pinocchio-rejects",
        _robot_scenario(_urdf(limit='<limit lower="-3" upper="3" effort="10" velocity="5"/><dynamics damping="x"/>')),
        ["run", "{tmp}/s.toml"],
        r"urdf: Pinocchio cannot read .*arm\.urdf: .* \(urdfdom: damping value \(x\) is not a valid float\)$",
    ),
    (
        "urdf-ill-conditioned",
        _robot_scenario(_urdf(mass="1e14")),
        ["run", "{tmp}/s.toml"],
        r"urdf: the mass matrix of arm\.urdf at q = 0 is singular or too ill-conditioned to simulate \(eigenvalues "
        r"0\.00\d+ to 1e\+14 kg or kg m\^2\)",
    ),
    (
        "urdf-symlink-loop",
        {**_robot_scenario(""), "arm.urdf": _symlink_loop},
        ["run", "{tmp}/s.toml"],
        r"urdf: cannot read .*arm\.urdf: Too many levels of symbolic links; allowed: a readable URDF file",
    ),
    (
        "urdf-fifo",
        {**_robot_scenario(""), "arm.urdf": os.mkfifo},
        ["run", "{tmp}/s.toml"],
        r"urdf: .*arm\.urdf is not a regular file \(a pipe, socket or device\); allowed: a URDF file",
    ),
    (
        "scenario-fifo",
        {"s.toml": os.mkfifo},
        ["run", "{tmp}/s.toml"],
        r"scenario: .*s\.toml is not a regular file \(a pipe, socket or device\); allowed: a \.toml file",
    ),
    (
        "scenario-dev-zero",
        {"s.toml": Path("/dev/zero")},
        ["run", "{tmp}/s.toml"],
        r"scenario: .*s\.toml is not a regular file",
    ),
    (
        "robot-toml-too-large",
        {"robot.toml": _sparse(MAX_INPUT_BYTES + 1), "s.toml": PAPER.replace('"paper-3r"', '"robot.toml"')},
        ["run", "{tmp}/s.toml"],
        r"robot: .*robot\.toml is larger than 16 MiB; allowed: a \.toml file of at most 16 MiB",
    ),
    (
        "mount-mass-1e308",
        _mounted(MOUNT_ROBOT.replace("mass = 12.0", "mass = 1e308")),
        ["run", "{tmp}/s.toml"],
        r"mount\.mass: must be at most 1e\+15 in magnitude \(SI units\), got 1e\+308",
    ),
    (
        "mount-stiffness-1e308",
        _mounted(MOUNT_ROBOT.replace("stiffness = [8000.0, 8000.0]", "stiffness = [1e308, 8000.0]")),
        ["run", "{tmp}/s.toml"],
        r"mount\.stiffness: must be at most 1e\+15 in magnitude \(SI units\), got \[1e\+308, 8000\.0\]",
    ),
    (
        "mount-inertia-triangle",
        _mounted(MOUNT_ROBOT.replace("inertia = [0.3, 0.3, 0.5]", "inertia = [0.1, 0.1, 5.0]")),
        ["run", "{tmp}/s.toml"],
        r"mount\.inertia: principal moments \[0\.1, 0\.1, 5\.0\] kg m\^2 break the triangle inequality",
    ),
    (
        "lock-1e308",
        _mounted(MOUNT_ROBOT.replace("finger = 0.02", "finger = 1e308")),
        ["run", "{tmp}/s.toml"],
        r"lock\.finger: must be at most 1e\+15 in magnitude",
    ),
    (
        "lock-outside-limits",
        _mounted(MOUNT_ROBOT.replace("finger = 0.02", "finger = 0.5")),
        ["run", "{tmp}/s.toml"],
        r"lock\.finger: 0\.5 is outside the joint's limits \[0\.01, 0\.04\] \(m or rad\) in arm\.urdf",
    ),
    (
        "lock-bad-origin",
        _mounted(finger=FINGER.replace('xyz="0.1 0 0"', 'xyz="0.1 0"')),
        ["run", "{tmp}/s.toml"],
        r"urdf: joint 'finger' <origin> has xyz='0\.1 0'; allowed: 3 finite numbers",
    ),
    (
        "lock-bad-limit",
        _mounted(MOUNT_ROBOT.replace("finger = 0.02\n", ""), FINGER.replace('lower="0.01"', 'lower="low"')),
        ["run", "{tmp}/s.toml"],
        r"urdf: joint 'finger' <limit> has lower='low'; allowed: a finite number",
    ),
    (
        "preset-list",
        {"robot.toml": 'preset = ["paper-3r"]\n[[base]]\nstiffness = 500.0\ndamping = 1.0\n',
         "s.toml": PAPER.replace('"paper-3r"', '"robot.toml"')},
        ["run", "{tmp}/s.toml"],
        r"preset: unknown \['paper-3r'\]; allowed: paper-3r, planar-4r-xy$",
    ),
    (
        "controller-list",
        {"s.toml": PAPER.replace("[initial]", 'controller = ["pinv"]\n[initial]')},
        ["run", "{tmp}/s.toml"],
        r"controller: unknown \['pinv'\]; allowed: extended-jacobian, pinv, ",
    ),
    (
        "robot-list",
        {"s.toml": PAPER.replace('robot = "paper-3r"', 'robot = ["paper-3r"]')},
        ["run", "{tmp}/s.toml"],
        r"robot: must be a preset name or a path to a robot TOML, got \['paper-3r'\]$",
    ),
    (
        "sweep-controllers-nested",
        {"w.toml": SWEEP.replace('controllers = ["pinv-vs"]', 'controllers = [["pinv"]]')},
        ["sweep", "{tmp}/w.toml", "--out", "{tmp}/out"],
        r"controllers: unknown \['pinv'\]; allowed: extended-jacobian, pinv, ",
    ),
    (
        "singularity-map-resolution",
        {},
        ["singularity-map", "--resolution", "100000", "--out", "{tmp}/out"],
        r"--resolution: must be a whole number of grid points per axis from 2 to 1441, got 100000",
    ),
    (
        "singularity-map-robot-mismatch",
        {},
        ["singularity-map", "paper-3r", "--scenario", "planar-4r-xy", "--out", "{tmp}/out"],
        r"--scenario: planar-4r-xy is written for robot planar-4r-xy \(k = 2, n = 4\), the map is of paper-3r \(k = 1, "
        r"n = 3\)",
    ),
    (
        "sweep-grid-count",
        {"w.toml": SWEEP.replace("x = [0.55, 0.75, 3]", "x = [0.55, 0.75, 100000]")},
        ["sweep", "{tmp}/w.toml", "--out", "{tmp}/out"],
        r"start\.x, start\.y: 200000 start points; allowed: at most 100000",
    ),
    (
        "sweep-workers-0",
        {"w.toml": SWEEP},
        ["sweep", "{tmp}/w.toml", "--out", "{tmp}/out", "--workers", "0"],
        r"--workers: must be a whole number >= 1, got 0",
    ),
    (
        "robustness-control-rate-1e9",
        {},
        ["robustness", "paper-fast", "--control-rates", "1e9", "--out", "{tmp}/out"],
        r"--control-rates: .* is 6e\+09 control steps; allowed: at most 1e\+09",
    ),
    (
        "robustness-control-rate-low",
        {},
        ["robustness", "paper-fast", "--control-rates", "0.5", "--out", "{tmp}/out"],
        r"--control-rates: 0\.5 Hz is below 1 Hz, where the plant's 1 ms step takes 1000 substeps per control step; "
        r"allowed: rates >= 1 Hz",
    ),
    (
        "robustness-accel-noise-negative",
        {},
        ["robustness", "paper-fast", "--accel-noise", "-1", "--base-acceleration", "measured", "--out", "{tmp}/out"],
        r"--accel-noise: must be >= 0, got -1",
    ),
    (
        "robustness-velocity-noise-negative",
        {},
        ["robustness", "paper-fast", "--velocity-noise", "-1", "--out", "{tmp}/out"],
        r"--velocity-noise: must be >= 0, got -1",
    ),
    (
        "robustness-torque-limit-negative",
        {},
        ["robustness", "paper-fast", "--torque-limit", "-5", "--out", "{tmp}/out"],
        r"--torque-limit: must be > 0, got \[-5\.0, -5\.0, -5\.0\]",
    ),
    (
        "robustness-samples-huge",
        {},
        ["robustness", "paper-fast", "--samples", "100000000", "--out", "{tmp}/out"],
        r"--samples: must be a whole number from 1 to 10000, got 100000000",
    ),
    (
        "benchmark-draws-huge",
        {},
        ["benchmark", "paper-fast", "--draws", "1000000000", "--out", "{tmp}/out"],
        r"--draws: must be a whole number from 0 to 1000, got 1000000000",
    ),
    (
        "sweep-workers-huge",
        {"w.toml": SWEEP},
        ["sweep", "{tmp}/w.toml", "--out", "{tmp}/out", "--workers", "100000"],
        r"--workers: 100000 local processes; allowed: at most \d+ \(4 per core of this machine",
    ),
    (
        "sweep-duration-memory",
        {"w.toml": SWEEP.replace("durations = [1.0]", "durations = [9e5]")},
        ["sweep", "{tmp}/w.toml", "--out", "{tmp}/out"],
        r"path\.durations: a case of T = 900000 s \(settle 3 s\) needs about [0-9.e+]+ GiB \(900003001 control "
        r"samples, 900003001 logged\), above a run's budget of",
    ),
    (
        "sweep-case-file-folder",
        {"w.toml": SWEEP, f"out/cases/{CASE}.json/x": ""},
        ["sweep", "{tmp}/w.toml", "--out", "{tmp}/out"],
        rf"--out: .*out/cases/{CASE}\.json is not a file; allowed: the case files flexbase writes there",
    ),
    (
        "sweep-case-lock-folder",
        {"w.toml": SWEEP, f"out/cases/{CASE}.lock/x": ""},
        ["sweep", "{tmp}/w.toml", "--out", "{tmp}/out"],
        rf"--out: .*out/cases/{CASE}\.lock is not a file",
    ),
    (
        "singularity-map-seed-negative",
        {},
        ["singularity-map", "planar-4r-xy", "--seed", "-1", "--out", "{tmp}/out"],
        r"--seed: must be a whole number >= 0, got -1",
    ),
    *(
        (f"singularity-map-threshold-{name}", {},
         ["singularity-map", "planar-4r-xy", "--b-b-threshold", value, "--out", "{tmp}/out"], pattern)
        for name, value, pattern in (
            ("zero", "0", r"--b-b-threshold: must be a finite number > 0, got 0"),
            ("negative", "-1", r"--b-b-threshold: must be a finite number > 0, got -1"),
            ("nan", "nan", r"--b-b-threshold: must be finite \(no NaN or inf\), got nan"),
            ("inf", "inf", r"--b-b-threshold: must be finite \(no NaN or inf\), got inf"),
        )
    ),
    (
        "singularity-map-samples-huge",
        {},
        ["singularity-map", "planar-4r-xy", "--samples", "1000000000", "--out", "{tmp}/out"],
        r"--samples: must be a whole number from 10 to 1000000, got 1000000000",
    ),
    (
        "singularity-map-scenario-of-another-robot",
        {},
        ["singularity-map", "flex7", "--scenario", "paper-fast", "--out", "{tmp}/out"],
        r"--scenario: paper-fast is written for robot paper-3r \(k = 1, n = 3\), the map is of .*flex7\.toml "
        r"\(k = 4, n = 7\)",
    ),
    (
        "animate-truncated-csv",
        {"run/timeseries.csv": BROKEN_CSV, "run/summary.json": '{"robot": "paper-3r"}'},
        ["animate", "{tmp}/run", "--out", "{tmp}/a.gif"],
        r"RESULT_DIR: .*timeseries\.csv cannot be read as the CSV flexbase run writes",
    ),
    (
        "animate-malformed-summary",
        {"run/timeseries.csv": BROKEN_CSV, "run/summary.json": '{"robot": "paper-3r"'},
        ["animate", "{tmp}/run", "--out", "{tmp}/a.gif"],
        r"RESULT_DIR: .*summary\.json is not valid JSON",
    ),
    (
        "animate-summary-not-an-object",
        {"run/timeseries.csv": BROKEN_CSV, "run/summary.json": "[]"},
        ["animate", "{tmp}/run", "--out", "{tmp}/a.gif"],
        r"RESULT_DIR: .*summary\.json holds list, not a JSON object",
    ),
    (
        "run-folder-without-settings",
        {"old/summary.json": '{"scenario": "paper-fast"}'},
        ["run", "{tmp}/old"],
        r"scenario: .*old/summary\.json has no settings",
    ),
    (
        "identify-width-inf",
        {"log.csv": STILL_LOG},
        ["identify", "{tmp}/log.csv", "--robot", "paper-3r", "--width", "inf"],
        r"--width: must be a finite number of seconds >= 0\.001 \(the log's sample interval.*got inf",
    ),
    (
        "identify-width-1e308",
        {"log.csv": STILL_LOG},
        ["identify", "{tmp}/log.csv", "--robot", "paper-3r", "--width", "1e308"],
        r"--width: 1e\+308 s is a filter window longer than the log \(100 rows of 0\.001 s\); allowed: at most",
    ),
    (
        "identify-width-1e-300",
        {"log.csv": STILL_LOG},
        ["identify", "{tmp}/log.csv", "--robot", "paper-3r", "--width", "1e-300"],
        r"--width: must be a finite number of seconds >= 0\.001 .*got 1e-300",
    ),
    (
        "identify-log-value-1e308",
        {"log.csv": STILL_LOG.replace("0.006,0,", "0.006,1e308,")},
        ["identify", "{tmp}/log.csv", "--robot", "paper-3r"],
        r"LOG: column xi_1, data row 7: 1e\+308 is out of range; allowed: finite numbers of magnitude at most 1e\+30",
    ),
    (
        "identify-log-symlink-loop",
        {"loop-a.csv": Path("loop-b.csv"), "loop-b.csv": Path("loop-a.csv")},
        ["identify", "{tmp}/loop-a.csv", "--robot", "paper-3r"],
        r"LOG: cannot read .*loop-a\.csv: Too many levels of symbolic links",
    ),
    (
        "identify-out-folder",
        {"log.csv": STILL_LOG, "ident.toml/keep": ""},
        ["identify", "{tmp}/log.csv", "--robot", "paper-3r", "--out", "{tmp}/ident.toml"],
        r"--out: .*ident\.toml is a folder; allowed: the name of a \.toml file",
    ),
]


@pytest.mark.parametrize("files, argv, pattern", [r[1:] for r in ROWS], ids=[r[0] for r in ROWS])
def test_bad_input_is_one_line_exit_2_naming_the_field(tmp_path, capfd, monkeypatch, files, argv, pattern):
    monkeypatch.chdir(tmp_path)  # the default output folders (results/...) land here
    for name, content in files.items():
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, Path):
            path.symlink_to(content)
        elif callable(content):
            content(path)
        else:
            path.write_bytes(content) if isinstance(content, bytes) else path.write_text(content)
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    assert main([a.replace("{tmp}", str(tmp_path)) for a in argv]) == 2
    out, err = capfd.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and re.match("flexbase: error: " + pattern, lines[0]), err
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before  # nothing created


def test_the_table_in_the_docs_has_a_row_for_every_case():
    table = (Path(__file__).parents[1] / "docs" / "bad-inputs.md").read_text()
    ids = re.findall(r"^\| `([a-z0-9-]+)` \|", table, re.MULTILINE)
    assert ids == [r[0] for r in ROWS]


def test_a_urdf_joint_without_limit_is_accepted(tmp_path):
    from flexbase.robots.schema import load_robot

    for name, text in _robot_scenario(_urdf(limit="")).items():
        (tmp_path / name).write_text(text)
    robot = load_robot(str(tmp_path / "robot.toml"))
    assert (robot.k, robot.n) == (1, 3)
