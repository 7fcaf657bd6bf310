"""Every row of docs/bad-inputs.md: the input, the one-line message (exit 2, the field named), nothing left behind.

Each case calls ``flexbase.cli.main`` in-process (``capfd`` also sees what C++ code writes to file descriptor 2);
none of them simulates anything.
"""

import os
import re
from pathlib import Path

import pytest
from conftest import ROOT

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
WAYPOINTS = PAPER.replace(
    'type = "line"\ndisplacement = [-1.0, 0.0]\nduration = 9.0',
    'type = "waypoints"\npoints = [[0.5, 0.45], [0.2, 0.3], [-0.1, 0.35]]\ntimes = [1.5, 3.0, 4.5]',
)
HOLD = PAPER.replace('type = "line"\ndisplacement = [-1.0, 0.0]', 'type = "hold"')
TRAJECTORY = PAPER.replace('type = "line"\ndisplacement = [-1.0, 0.0]\nduration = 9.0',
                           'type = "trajectory"\nfile = "traj.csv"')
#: A trajectory file from paper-3r's initial tip (to 1e-8 m).
TRAJ_CSV = "t,p_x,p_y\n0,0.77133523,0.31212186\n0.5,0.7,0.31\n1.0,0.65,0.3\n"
CIRCLE = PAPER.replace('type = "line"\ndisplacement = [-1.0, 0.0]\nduration = 9.0',
                       'type = "circle"\ncenter = [0.67, 0.31]\nangle = 1.0\nduration = 2.0')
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

#: A paper-3r run folder written here (not by flexbase run): 3 rows, the base 10 mm out at the middle one.
RUN_CSV = "t,xi_1,q_1,q_2,q_3,tip_x,tip_y,tip_des_x,tip_des_y\n" + "".join(
    f"{t},{xi},0,0.5,0.5,0.7,0.3,0.7,0.3\n" for t, xi in ((0.0, 0.0), (0.001, 0.01), (0.002, 0.0))
)
RUN_SUMMARY = '{"robot": "paper-3r", "scenario": "s", "controller": "pinv-vs", "plant": "pinocchio"}'


def _run_folder(csv: str = RUN_CSV) -> dict:
    """The files of a result folder ``run`` with ``csv`` as its timeseries.csv."""
    return {"run/timeseries.csv": csv, "run/summary.json": RUN_SUMMARY}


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
        "vs-cutoff-above-1",
        {"s.toml": PAPER + "[gains]\nvs_cutoff = 1.5\n"},
        ["run", "{tmp}/s.toml"],
        r"gains\.vs_cutoff: must be from 0 to below 1 \(dimensionless\), got 1\.5",
    ),
    (
        "b-b-threshold-zero",
        {"s.toml": PAPER + "[gains]\nb_b_threshold = 0.0\n"},
        ["run", "{tmp}/s.toml"],
        r"gains\.b_b_threshold: must be > 0, got 0\.0",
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
        # tested against what a run allocates in tests/results/test_result_folders.py)
        r"--max-memory: the run needs about 1\.[0-9]+ GiB \(2003001 control samples, 2003001 logged\) beside the "
        r"0\.[0-9]+ GiB this process holds, above the budget of 0\.0977 GiB",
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
        r"controller: unknown \['pinv'\]; allowed: extended-jacobian, mpc, optimal, pinv, ",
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
        r"controllers: unknown \['pinv'\]; allowed: extended-jacobian, mpc, optimal, pinv, ",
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
        r"RESULT_DIR: .*run/timeseries\.csv: column q_1, data row 2: nan \(empty or not finite\)",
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
        r"--out: .*ident\.toml is a folder; allowed: a file",
    ),
    (
        "log-rate-tiny",
        {"s.toml": PAPER + "[simulation]\nlog_rate = 1e-300\n"},
        ["run", "{tmp}/s.toml"],
        r"simulation\.log_rate: must be > 0 Hz, .* whole number >= 1 of samples in path\.duration \+ settle = 12 s, "
        r"got 1e-300",
    ),
    (
        "accel-noise-with-model",
        {"s.toml": PAPER + "[simulation]\naccel_noise = 0.1\n"},
        ["run", "{tmp}/s.toml"],
        r"simulation\.accel_noise: 0\.1 m/s\^2 is noise on the measured base acceleration, and "
        r"simulation\.base_acceleration = 'model' takes the model's prediction instead; allowed: "
        r"base_acceleration = \"measured\", or accel_noise = 0",
    ),
    ("max-memory-not-a-size", {}, ["run", "paper-fast", "--max-memory", "."],
     r"--max-memory: cannot read '\.' as a size"),
    (
        "max-memory-above-ram",
        {},
        ["run", "paper-fast", "--max-memory", "1e30"],
        r"--max-memory: 1e30 is more than the RAM of this machine; allowed: a number of bytes > 0 and at most the RAM",
    ),
    ("run-scenario-empty", {}, ["run", ""], r"scenario: must not be empty \(see flexbase run --help\)"),
    ("out-empty", {}, ["run", "paper-fast", "--out", ""], r"--out: must not be empty; allowed: a folder"),
    (
        "out-name-too-long",
        {},
        ["run", "paper-fast", "--out", "{tmp}/" + "x" * 300],
        r"--out: the name x{24}\.\.\. is 300 bytes long; allowed: at most \d+ bytes per name",
    ),
    (
        "out-existing-file",
        {"taken": "a file"},
        ["run", "paper-fast", "--out", "{tmp}/taken"],
        r"--out: cannot create .*taken: .*taken is a file, not a folder",
    ),
    (
        "out-symlink-loop",
        {"loop-a": Path("loop-b"), "loop-b": Path("loop-a")},
        ["run", "paper-fast", "--out", "{tmp}/loop-a/run"],
        r"--out: cannot use .*loop-a/run: .*loop-a: Too many levels of symbolic links",
    ),
    (
        "out-dangling-symlink",
        {"gone": Path("nowhere")},
        ["run", "paper-fast", "--out", "{tmp}/gone"],
        r"--out: cannot use .*gone: .*gone is a symbolic link to nowhere, which does not exist",
    ),
    (
        "out-file-name-too-long-with-prefix",
        _run_folder(),
        ["animate", "{tmp}/run", "--out", "{tmp}/" + "a" * 246 + ".gif"],  # 250 bytes: flexbase writes under a longer
        r"--out: the name a{24}\.\.\. is 250 bytes long; allowed: at most \d+ bytes per name \(the file system's limit "
        r"less the temporary name's prefix\)",
    ),
    (
        "animate-out-missing-folder",
        _run_folder(),
        ["animate", "{tmp}/run", "--out", "{tmp}/missing/a.gif"],
        r"--out: folder .*missing does not exist; allowed: a file in an existing folder",
    ),
    (
        "animate-out-folder",
        {**_run_folder(), "a.gif/keep": ""},
        ["animate", "{tmp}/run", "--out", "{tmp}/a.gif"],
        r"--out: .*a\.gif is a folder; allowed: a file",
    ),
    ("animate-out-empty", _run_folder(), ["animate", "{tmp}/run", "--out", ""], r"--out: must not be empty"),
    ("view-out-empty", _run_folder(), ["view", "{tmp}/run", "--out", ""], r"--out: must not be empty"),
    (
        "view-empty-csv",
        _run_folder(""),
        ["view", "{tmp}/run", "--out", "{tmp}/v.html"],
        r"RESULT_DIR: .*run/timeseries\.csv is not a CSV table: No columns to parse from file",
    ),
    (
        "animate-empty-csv",
        _run_folder(""),
        ["animate", "{tmp}/run", "--out", "{tmp}/a.gif"],
        r"RESULT_DIR: .*run/timeseries\.csv is not a CSV table: No columns to parse from file",
    ),
    (
        "view-header-only",
        _run_folder(RUN_CSV.splitlines()[0] + "\n"),
        ["view", "{tmp}/run", "--out", "{tmp}/v.html"],
        r"RESULT_DIR: .*run/timeseries\.csv has no rows",
    ),
    (
        "view-not-a-number",
        _run_folder(RUN_CSV.replace("0.001,", "abc,")),
        ["view", "{tmp}/run", "--out", "{tmp}/v.html"],
        r"RESULT_DIR: .*run/timeseries\.csv: column t, data row 2: 'abc' is not a number",
    ),
    (
        "view-value-1e308",
        _run_folder(RUN_CSV.replace("0.001,0.01,", "0.001,1e308,")),
        ["view", "{tmp}/run", "--out", "{tmp}/v.html"],
        r"RESULT_DIR: .*run/timeseries\.csv: column xi_1, data row 2: 1e\+308 is out of range; allowed: finite numbers "
        r"of magnitude at most 1e\+30",
    ),
    (
        "view-time-not-increasing",
        _run_folder(RUN_CSV.replace("0.002,", "0.001,")),
        ["view", "{tmp}/run", "--out", "{tmp}/v.html"],
        r"RESULT_DIR: .*run/timeseries\.csv: column t: must increase from row to row; data row 3 has t = 0\.001 s "
        r"after t = 0\.001 s",
    ),
    (
        "view-folder-without-timeseries",
        {"run/summary.json": RUN_SUMMARY},
        ["view", "{tmp}/run", "--out", "{tmp}/v.html"],
        r"RESULT_DIR: .*run has no timeseries\.csv",
    ),
    *(
        (f"view-exaggerate-{name}", _run_folder(),
         ["view", "{tmp}/run", "--exaggerate", value, "--out", "{tmp}/v.html"], pattern)
        for name, value, pattern in (
            # paper-3r's reach is 0.9 m (0.4 + 0.3 + 0.2), the base's peak deflection 0.01 m: drawn within 10 reaches,
            # at most 900 times
            ("1e308", "1e308", r"--exaggerate: 1e\+308 draws the base's peak deflection \(0\.01 m, 0 rad\) beyond 10 "
                               r"times the arm's reach \(0\.9 m\) or half a turn; allowed: a number > 0 up to 900$"),
            ("901", "901", r"--exaggerate: 901 draws .* allowed: a number > 0 up to 900$"),
            ("nan", "nan", r"--exaggerate: must be a finite number > 0 \(1 shows the true deflection\), got nan"),
            ("inf", "inf", r"--exaggerate: must be a finite number > 0 .*got inf"),
            ("zero", "0", r"--exaggerate: must be a finite number > 0 .*got 0"),
            ("negative", "-2", r"--exaggerate: must be a finite number > 0 .*got -2"),
            ("text", "big", r"--exaggerate: invalid float value: 'big' \(see flexbase view --help\)"),
        )
    ),
    ("reproduce-out-file", {"taken": "a file"}, ["reproduce", "--out", "{tmp}/taken"],
     r"--out: cannot create .*taken: .*taken is a file, not a folder"),
    ("singularity-map-out-empty", {}, ["singularity-map", "--out", ""], r"--out: must not be empty"),
    ("sweep-scheduler-empty", {"w.toml": SWEEP}, ["sweep", "{tmp}/w.toml", "--scheduler", ""],
     r"--scheduler: must not be empty"),
    ("robustness-identified-empty", {}, ["robustness", "paper-fast", "--identified", ""],
     r"--identified: must not be empty"),
    ("benchmark-scenario-empty", {}, ["benchmark", ""], r"SCENARIO: must not be empty"),
    ("identify-out-empty", {"log.csv": STILL_LOG}, ["identify", "{tmp}/log.csv", "--robot", "paper-3r", "--out", ""],
     r"--out: must not be empty; allowed: a file"),
    (
        "identify-out-name-too-long",
        {"log.csv": STILL_LOG},
        ["identify", "{tmp}/log.csv", "--robot", "paper-3r", "--out", "{tmp}/" + "i" * 300 + ".toml"],
        r"--out: the name i{24}\.\.\. is 305 bytes long; allowed: at most \d+ bytes per name",
    ),
    (
        "cli-not-a-number",
        {},
        ["robustness", "paper-fast", "--samples", "many"],
        r"--samples: invalid int value: 'many' \(see flexbase robustness --help\)",
    ),
    (
        "disturbance-on-unknown",
        {"s.toml": PAPER + '[[disturbance]]\non = "arm"\nforce = [1.0, 0.0]\nstart = 1.0\nduration = 0.1\n'},
        ["run", "{tmp}/s.toml"],
        r"disturbance\[0\]\.on: unknown 'arm'; allowed: base, tip",
    ),
    (
        "disturbance-force-length",
        {"s.toml": PAPER + '[[disturbance]]\non = "base"\nforce = [1.0, 0.0, 0.0]\nstart = 1.0\nduration = 0.1\n'},
        ["run", "{tmp}/s.toml"],
        r"disturbance\[0\]\.force: must have 1 values, got 3",
    ),
    (
        "disturbance-missing-key",
        {"s.toml": PAPER + '[[disturbance]]\non = "tip"\nforce = [1.0, 0.0, 0.0]\nstart = 1.0\n'},
        ["run", "{tmp}/s.toml"],
        r"disturbance\[0\]\.duration: required key is missing; allowed: a table with on, force, start, duration",
    ),
    (
        "disturbance-shorter-than-a-step",
        {"s.toml": PAPER + '[[disturbance]]\non = "tip"\nforce = [1.0, 0.0, 0.0]\nstart = 1.0\nduration = 1e-4\n'},
        ["run", "{tmp}/s.toml"],
        r"disturbance\[0\]\.duration: 0\.0001 s is shorter than one control step \(0\.001 s\); allowed: at least one",
    ),
    (
        "disturbance-after-the-end",
        {"s.toml": PAPER + '[[disturbance]]\non = "tip"\nforce = [1.0, 0.0, 0.0]\nstart = 100.0\nduration = 0.1\n'},
        ["run", "{tmp}/s.toml"],
        r"disturbance\[0\]\.start: 100 s is not before the run's end, path\.duration \+ settle = 12 s",
    ),
    (
        "payload-mass-zero",
        {"s.toml": PAPER + '[[payload]]\nmass = 0.0\ncom = [0.0, 0.0, 0.0]\n'},
        ["run", "{tmp}/s.toml"],
        r"payload\[0\]\.mass: must be > 0, got 0\.0",
    ),
    (
        "payload-release-before-attach",
        {"s.toml": PAPER + '[[payload]]\nmass = 1.0\ncom = [0.0, 0.0, 0.0]\nattach = 2.0\nrelease = 1.0\n'},
        ["run", "{tmp}/s.toml"],
        r"payload\[0\]\.release: must be after attach = 2 s, got 1\.0",
    ),
    (
        "payload-inertia-triangle",
        {"s.toml": PAPER + '[[payload]]\nmass = 1.0\ncom = [0.0, 0.0, 0.0]\ninertia = [1.0, 0.1, 0.1]\n'},
        ["run", "{tmp}/s.toml"],
        r"payload\[0\]\.inertia: principal moments \[0\.1, 0\.1, 1\.0\] kg m\^2 break the triangle inequality",
    ),
    (
        "payload-known-not-bool",
        {"s.toml": PAPER + '[[payload]]\nmass = 1.0\ncom = [0.0, 0.0, 0.0]\nknown = "yes"\n'},
        ["run", "{tmp}/s.toml"],
        r"payload\[0\]\.known: must be true or false, got 'yes'",
    ),
    (
        "limits-unknown-source",
        {"s.toml": PAPER + '[limits]\nposition = "yes"\n'},
        ["run", "{tmp}/s.toml"],
        r"limits\.position: unknown 'yes'; allowed: urdf, none",
    ),
    (
        "limits-on-violation-unknown",
        {"s.toml": PAPER + '[limits]\non_violation = "halt"\n'},
        ["run", "{tmp}/s.toml"],
        r"limits\.on_violation: unknown 'halt'; allowed: report, stop",
    ),
    (
        "limits-unknown-key",
        {"s.toml": PAPER + '[limits]\neffort = "urdf"\n'},
        ["run", "{tmp}/s.toml"],
        r"limits\.effort: unknown key; allowed: position, velocity, torque, on_violation",
    ),
    (
        "waypoints-times-unsorted",
        {"s.toml": WAYPOINTS.replace("times = [1.5, 3.0, 4.5]", "times = [1.5, 1.0, 4.5]")},
        ["run", "{tmp}/s.toml"],
        r"path\.times: must increase from 0 \(the start\), got times\[1\] = 1 s after times\[0\] = 1\.5 s$",
    ),
    (
        "waypoints-times-count",
        {"s.toml": WAYPOINTS.replace("times = [1.5, 3.0, 4.5]", "times = [1.5, 3.0]")},
        ["run", "{tmp}/s.toml"],
        r"path\.times: one time per point, got 2 times for 3 points$",
    ),
    (
        "waypoints-nan",
        {"s.toml": WAYPOINTS.replace("[0.2, 0.3]", "[0.2, nan]")},
        ["run", "{tmp}/s.toml"],
        r"path\.points: .*nan",
    ),
    (
        "waypoints-outside-reach",
        {"s.toml": WAYPOINTS.replace("[0.2, 0.3]", "[2.5, 0.3]")},
        ["run", "{tmp}/s.toml", "--out", "{tmp}/out"],  # found with the model, once the run's folder is made
        r"path\.points\[1\]: \[2\.5, 0\.3\] m is out of the arm's reach \(distance .* m from joint 1 at the start; "
        r"reachable: .* < r < .* m\)$",
    ),
    (
        "waypoints-key-of-line",
        {"s.toml": WAYPOINTS + "displacement = [-1.0, 0.0]\n"},
        ["run", "{tmp}/s.toml"],
        r"path\.displacement: belongs to path type line, not waypoints; allowed: type, points, times, orientations$",
    ),
    (
        "waypoints-duration",
        {"s.toml": WAYPOINTS.replace("times =", "duration = 4.5\ntimes =")},
        ["run", "{tmp}/s.toml"],
        r"path\.duration: belongs to path type line and circle and hold, not waypoints; allowed: type, points, times, "
        r"orientations$",
    ),
    (
        "waypoints-orientations-planar",
        {"s.toml": WAYPOINTS + "orientations = [[0.0, 0.0, 0.1], [0.0, 0.0, 0.2], [0.0, 0.0, 0.3]]\n"},
        ["run", "{tmp}/s.toml"],
        r'path\.orientations: only for the pose task \(task = "pose"\); this robot\'s task is position-2d$',
    ),
    (
        "hold-key-of-waypoints",
        {"s.toml": HOLD + "points = [[0.5, 0.45]]\n"},
        ["run", "{tmp}/s.toml"],
        r"path\.points: belongs to path type waypoints, not hold; allowed: type, duration$",
    ),
    (
        "trajectory-times-unsorted",
        {"s.toml": TRAJECTORY, "traj.csv": TRAJ_CSV.replace("1.0,0.65", "0.4,0.65")},
        ["run", "{tmp}/s.toml"],
        r"path\.file: traj\.csv line 4: t must increase, got 0\.4 s after 0\.5 s$",
    ),
    (
        "trajectory-first-point-off",
        {"s.toml": TRAJECTORY, "traj.csv": TRAJ_CSV.replace("0,0.77133523", "0,0.76")},
        ["run", "{tmp}/s.toml", "--out", "{tmp}/out"],  # found with the model, once the run's folder is made
        r"path\.file: the first point \[0\.76, 0\.31212186\] is 11\.34 mm from the tip's start \[0\.771335, "
        r"0\.312122\]; allowed: at most 1 mm$",
    ),
    (
        "trajectory-nan-row",
        {"s.toml": TRAJECTORY, "traj.csv": TRAJ_CSV.replace("0.5,0.7", "0.5,nan")},
        ["run", "{tmp}/s.toml"],
        r"path\.file: traj\.csv line 3, column p_x: must be a finite number, got 'nan'$",
    ),
    (
        "trajectory-columns",
        {"s.toml": TRAJECTORY, "traj.csv": TRAJ_CSV.replace("t,p_x,p_y", "t,x,y")},
        ["run", "{tmp}/s.toml"],
        r"path\.file: traj\.csv has the columns t, x, y; allowed: t, p_x, p_y and optionally all of v_x, v_y, a_x, "
        r"a_y \(task of 2 values\)$",
    ),
    (
        "trajectory-no-file",
        {"s.toml": TRAJECTORY},
        ["run", "{tmp}/s.toml"],
        r"path\.file: no such file: .*traj\.csv$",
    ),
    (
        "trajectory-duration",
        {"s.toml": TRAJECTORY + "duration = 1.0\n", "traj.csv": TRAJ_CSV},
        ["run", "{tmp}/s.toml"],
        r"path\.duration: belongs to path type line and circle and hold, not trajectory; allowed: type, file$",
    ),
    (
        "circle-center-at-start",
        {"s.toml": CIRCLE.replace("[0.67, 0.31]", "[0.77133523, 0.31212186]")},
        ["run", "{tmp}/s.toml", "--out", "{tmp}/out"],
        r"path\.center: the tip's start is 0\.00 mm from the circle's axis; allowed: a radius above 1 mm",
    ),
    (
        "circle-angle-zero",
        {"s.toml": CIRCLE.replace("angle = 1.0", "angle = 0.0")},
        ["run", "{tmp}/s.toml"],
        r"path\.angle: must not be 0 \(the angle swept, rad, either sign\)$",
    ),
    (
        "circle-normal-planar",
        {"s.toml": CIRCLE + "normal = [1.0, 0.0, 0.0]\n"},
        ["run", "{tmp}/s.toml"],
        r"path\.normal: a planar task's circle turns about z; allowed: \[0, 0, 1\] or \[0, 0, -1\], got "
        r"\[1\.0, 0\.0, 0\.0\]$",
    ),
    (
        "circle-duration-missing",
        {"s.toml": CIRCLE.replace("duration = 2.0", "")},
        ["run", "{tmp}/s.toml"],
        r"path\.duration: required key is missing \(path type circle\)$",
    ),
    (
        "circle-key-of-line",
        {"s.toml": CIRCLE + "displacement = [0.1, 0.0]\n"},
        ["run", "{tmp}/s.toml"],
        r"path\.displacement: belongs to path type line, not circle; allowed: type, center, normal, angle, duration$",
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
    table = (ROOT / "docs" / "bad-inputs.md").read_text()
    ids = re.findall(r"^\| `([a-z0-9-]+)` \|", table, re.MULTILINE)
    assert ids == [r[0] for r in ROWS]


def test_a_urdf_joint_without_limit_is_accepted(tmp_path):
    from flexbase.robots.schema import load_robot

    for name, text in _robot_scenario(_urdf(limit="")).items():
        (tmp_path / name).write_text(text)
    robot = load_robot(str(tmp_path / "robot.toml"))
    assert (robot.k, robot.n) == (1, 3)



def test_names_that_become_paths_stay_inside_the_output_folder(tmp_path, capsys, monkeypatch):
    """A result folder whose summary.json names the scenario "../../../../x": `flexbase run DIR` writes its default
    folder results/x-pinv-vs-pinocchio (results.store.safe_name), nothing outside; the benchmark's case files of such
    a scenario stay in its cases folder."""
    import dataclasses
    import json

    from flexbase.analysis.benchmark import plan
    from flexbase.loop.scenario import load_scenario
    from flexbase.results.store import RecordStore, safe_name

    assert safe_name("../../../../x") == "x" and safe_name("..") == safe_name("") == "unnamed"
    assert safe_name("paper-fast (no gravity)") == "paper-fast_no_gravity" and safe_name("a/b c") == "a_b_c"
    long = safe_name("y" * 300)
    assert len(long) == 100 and long != safe_name("y" * 299)  # cut, and told apart by a hash of the whole
    scenario = load_scenario("paper-fast").replace(duration=1.0, settle=0.1)
    work = tmp_path / "1" / "2" / "3" / "4" / "5"  # where an escape would land: still inside tmp_path
    run = work / "old"
    run.mkdir(parents=True)
    (run / "summary.json").write_text(json.dumps({"scenario": "../../../../x", "settings": scenario.settings()}))
    monkeypatch.chdir(work)
    assert main(["run", str(run), "--no-plots"]) in (0, 3)
    assert capsys.readouterr().out.strip().endswith("wrote results/x-pinv-vs-pinocchio")
    written = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*") if p.is_file())
    assert all(p.startswith("1/2/3/4/5/old/") or p.startswith("1/2/3/4/5/results/x-pinv-vs-pinocchio/")
               for p in written), written
    cases = plan([dataclasses.replace(scenario, name="../../x")], ["pinv"], draws=1)
    store = RecordStore(tmp_path / "cases", "source")
    assert all(store.path(case).parent == store.folder and "/" not in case for case in cases), list(cases)


def test_velocity_noise_acts_with_the_model_base_acceleration():
    """velocity_noise is accepted with base_acceleration = "model" because it takes effect there: the control law
    reads the noisy base velocity (accel_noise is refused: row accel-noise-with-model)."""
    import numpy as np

    from flexbase.loop.scenario import load_scenario
    from flexbase.loop.simulate import simulate

    scenario = load_scenario("paper-fast").replace(duration=0.2, settle=0.0)
    assert scenario.base_acceleration == "model"
    clean = simulate(scenario).tau
    noisy = [simulate(scenario.replace(velocity_noise=1e-3)).tau for _ in range(2)]
    assert np.array_equal(noisy[0], noisy[1])  # seeded
    assert np.abs(noisy[0] - clean).max() > 1e-3 * np.abs(clean).max()


def test_numpy_warnings_are_not_printed_before_an_error_line(capfd, monkeypatch):
    """A RuntimeWarning raised while a bad input is found is not shown: the error's one line is; the warnings of a
    command that succeeds are shown after it."""
    import numpy as np

    from flexbase import cli
    from flexbase.errors import FlexbaseError

    def bad(args):
        np.log(np.zeros(1))  # RuntimeWarning: divide by zero
        raise FlexbaseError("--exaggerate: bad")

    def good(args):
        np.log(np.zeros(1))
        print("done")
        return 0

    for func, code in ((bad, 2), (good, 0)):
        monkeypatch.setattr(cli, "_list", func)
        assert main(["list"]) == code
        out, err = capfd.readouterr()
        if code == 2:
            assert err == "flexbase: error: --exaggerate: bad\n" and out == ""
        else:
            assert out == "done\n" and "RuntimeWarning: divide by zero" in err
