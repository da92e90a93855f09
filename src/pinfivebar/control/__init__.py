"""Control: the minimum-jerk planner, the controllers and the sampled loop's eigenvalues.

A controller is a small object with one method, ``torque(t, q, v)``, fed by a planned
reference; :mod:`~pinfivebar.control.stability` predicts from the linearised sampled
loop where a PD controller goes unstable (the same threshold found by simulation is in
:mod:`pinfivebar.simulation.thresholds`). Control may import the layers below it --
model, backends, robot, io -- but never simulation, viz or apps, which use it (layers
import downward only: model -> backends -> robot -> io -> control -> simulation -> viz
-> apps).
"""
