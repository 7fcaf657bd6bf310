"""The optimum as a reference (SPEC section 9): an optimal-control problem of eq. (1) solved by Crocoddyl.

- :mod:`flexbase.optimal.problem`: the problem (RK4 nodes of flexbase's dynamics by Pinocchio, the tip error,
  the base's vibration energy, a small torque cost; torque limits as bounds) and its derivatives;
- :mod:`flexbase.optimal.solve`: a scenario's problem (:class:`~flexbase.optimal.solve.Setup`), its solution
  (:class:`~flexbase.optimal.solve.OcpSolution`, coarse to fine by FDDP or box-FDDP) and the problem's
  cost of any logged run (:func:`~flexbase.optimal.solve.run_cost`);
- :mod:`flexbase.optimal.policy`: the closed-loop policy ``tau*_i + K*_i (x*_i - x)`` held over each node;
- :mod:`flexbase.optimal.mpc`: the same problem over a receding horizon.

The controllers ``optimal`` and ``mpc`` (:mod:`flexbase.controllers`) run them in flexbase's loop.
"""
