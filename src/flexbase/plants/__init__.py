"""Plants: what the controller's torques act on.

A plant is ``(step, params)`` with ``step(x, tau, dt, params) -> (x_next,
acc)``: the state one control step later under a zero-order hold on ``tau``,
and the accelerations ``[ab; ddq]`` at the start of the step.  ``pinocchio``
integrates eq. (1) by RK4 (compiled for planar chains); ``mujoco`` hands the
same robot to MuJoCo's own RK4.
"""
