"""The simulator: the log of a run (:mod:`pinhop.sim.trajectory`), the hybrid system's phases,
events and impacts (:mod:`pinhop.sim.hybrid`, :mod:`pinhop.sim.events`), continuous-time
simulation (:mod:`pinhop.sim.simulate`, the entry point ``simulate``), sampled-data simulation
(:mod:`pinhop.sim.sampled` on :mod:`pinhop.sim.routes`) and MuJoCo as a second plant
(:mod:`pinhop.sim.mujoco`). The simulator never knows which controller it runs.

Nothing is re-exported here: ``pinhop.sim.simulate`` is the module (``from pinhop.sim.simulate
import simulate``), not shadowed by its function; and MuJoCo is an optional dependency.
"""
