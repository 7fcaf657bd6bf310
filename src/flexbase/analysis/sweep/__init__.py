"""Workspace sweeps: many closed-loop runs over start positions, paths and controllers, with no lost work.

A sweep file (TOML) names a robot, the controllers, a set of start tip
positions with the rule that picks each start configuration, the paths
(directions, lengths, durations) and the success criteria::

    # first line: a description
    robot = "paper-3r"                       # preset, shipped robot or robot TOML path (relative to this file)
    controllers = ["pinv-vs", "extended-jacobian"]
    settle = 3.0                             # optional scenario keys: settle, control_rate, plant
    [start]
    x = [-0.9, 0.9, 40]                      # min, max, count [m]: a grid (points outside the
    y = [-0.9, 0.9, 40]                      #   workspace are recorded as outside) ...
    # z = [0.2, 0.6, 5]                      #   (a robot in space: x, y and z, x fastest, then y, then z)
    # points = [[0.77, 0.31], [0.6, 0.2]]    # ... or explicit points [m], each must be reachable
    rule = "nearest"                         # the start configuration nearest q_ref (below)
    q_ref = [0.0, 0.5, 0.5]                  # rad (default: the paper's; needed for any other robot)
    [path]
    directions = [[-1.0, 0.0]]               # normalised; 2 values (planar robots) or 3 (x, y, z)
    lengths = [1.0]                          # m
    durations = [9.0, 3.0]                   # s
    [success]                                # a case succeeds when it completed and stays within these
    max_tip_error_m = 1.0e-3
    peak_base_deflection_m = 0.02
    residual_base_deflection_m = 1.0e-3
    # also peak_base_vibration_m, residual_base_vibration_m: about the static equilibrium (robots under gravity)
    # [gains] and [simulation]: as in a scenario file, applied to every case

A direction is normalised after scaling by its largest component (so
``[1e308, 0]`` is ``[1, 0]``).  Everything is checked when the file is
loaded, before anything runs: the keys, every case's scenario settings,
that a case of each duration fits a run's memory budget
(:meth:`flexbase.loop.scenario.Scenario.check_memory`), at most
:data:`MAX_START_POINTS` start points and :data:`MAX_CASES` cases; a set-up of
many start points shows its progress on stderr.

Start points and directions have the tip position's dimension: 2 for a
planar chain (task ``position-2d``), 3 for any other robot (``position-3d``;
for ``pose`` the start orientation is left free and held along the path).
The rule ``nearest``: for a planar 3R arm on a one-direction base the exact
configuration on the point's self-motion manifold nearest ``q_ref``
(:func:`flexbase.analysis.self_motion.nearest_configuration`); for any
other robot the inverse-kinematics solution within the arm's joint limits
nearest ``q_ref``, base at its static equilibrium
(:class:`flexbase.analysis.ik.TipIK`).  A point with no such configuration
is *outside the workspace*.

A *case* is one start point, path and controller.  A start point outside the
workspace, or whose whole path is not inside the reachable workspace
(:func:`flexbase.loop.setup.check_path`: the annulus of a planar chain,
the reach ball of any other robot), is *outside* for that path: it is not
run and not counted in the shares (grey in the maps).
Every finished case is stored at once as ``OUT/cases/<case_id>.json``
(``case_id``: a hash of the case's parameters, so re-running the same sweep
into the same folder skips what is done, and a case is never stored twice);
a case that raised is stored with its error and run again next time, and so
is a case whose file cannot be read (not UTF-8 JSON, not a record: counted
in ``rerun_unreadable``).  The process running the sweep holds a case's
lock ``OUT/cases/<case_id>.lock`` (flock) from before the case is
submitted (to a local worker or a Dask cluster alike) until its record is
stored, and takes a lock only without waiting; at most
:func:`flexbase.analysis.execute.in_flight` cases are held at once.  So
two sweeps into one folder at once share the work: each skips the cases
the other holds, and once its own are stored (holding no lock) waits for
each skipped case's lock in turn and takes the stored record
(``run_by_another_process``), or runs the case itself if none was stored
(the other sweep died).  Each
record holds ``source``, the :func:`flexbase._jit.source_hash` of the code
that ran it: a case stored by other code (flexbase edited or upgraded since)
counts as not done and is run again, so one table never mixes versions; a
result from a Dask worker running other code than this machine is stored as
an error (and so run again next time).  At the
end ``OUT/table.parquet`` and ``OUT/table.csv`` (one row per case: its
parameters, ``success`` and every summary metric of SPEC section 5; lists as
JSON text) are assembled from the stored cases, with ``OUT/summary.json``
(the share of the reachable start points where each controller succeeds),
``OUT/success.png`` and ``OUT/peak_deflection.png``: one panel per
controller (columns) and per path and duration (rows); for a 3-D grid one
row per z slice too (every slice up to :data:`MAX_Z_SLICES`, else that many
evenly spaced ones from the lowest to the highest; the shares in the titles
are over the whole grid), and explicit 3-D points drawn projected along z.
"""

from .file import MAX_CASES, MAX_START_POINTS, Sweep, builtin_sweeps, load_sweep, sweep_from_dict
from .maps import MAX_Z_SLICES, POINT_MARKER_SIZE, map_figures
from .plan import plan, reachable, start_configurations
from .run import run_case, run_sweep
from .table import shares, succeeded, table

__all__ = ["MAX_CASES", "MAX_START_POINTS", "MAX_Z_SLICES", "POINT_MARKER_SIZE", "Sweep", "builtin_sweeps",
           "load_sweep", "map_figures", "plan", "reachable", "run_case", "run_sweep", "shares", "start_configurations",
           "succeeded", "sweep_from_dict", "table"]
