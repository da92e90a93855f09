"""Visualisation: Matplotlib figures and the static MeshCat scene.

Figures of simulation results, gain sweeps and workspaces, and the self-contained HTML
scene of a robot or a run. Matplotlib and MeshCat are imported only in the modules that
draw, so ``import pinfivebar`` stays headless. Viz may import every layer below it --
model, backends, robot, io, control, simulation -- but not apps (layers import downward
only: model -> backends -> robot -> io -> control -> simulation -> viz -> apps).
"""
