"""Analysis over many configurations and runs: singularity maps, workspace sweeps, robustness studies.

Modules
-------
self_motion      det J_vs over configurations; the self-motion manifold of a planar 3R arm; start configurations
singularity_map  joint-space and workspace maps of the algorithmic singularities, with a run's path drawn over them
execute          run many independent tasks on local processes or a Dask cluster, with a progress line
sweep            workspace sweeps from a sweep TOML: cases stored as they finish, table, shares and maps
robustness       seeded Monte Carlo over model error, sensor noise, control rate and torque limits
"""
