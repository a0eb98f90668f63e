"""The classic baselines every crowd-navigation paper compares against.

* :class:`ORCAPlanner` (``"orca"``): CrowdNav's ORCA robot, the reference RVO2.
* :class:`APFPlanner` (``"apf"``): an artificial potential field.
* :class:`DWAPlanner` (``"dwa"``): the dynamic window approach over the GBM's
  reachable velocities.
* :class:`MPCPlanner` (``"mpc"``): plain MPC with distance constraints on
  constant-velocity forecasts (CasADi), no velocity obstacles.
* :class:`StraightPlanner` (``"straight"``): to the goal at top speed.

Each is a :class:`~planners.base.Planner`: built from the env's control spec, it
reads observations only. The ORCA planner needs the ``[crowd]`` extra (``pyrvo``).
"""

from planners.baselines.apf import APFPlanner
from planners.baselines.dwa import DWAPlanner
from planners.baselines.mpc import MPCPlanner
from planners.baselines.orca import ORCAPlanner
from planners.baselines.straight import StraightPlanner

__all__ = ["APFPlanner", "DWAPlanner", "MPCPlanner", "ORCAPlanner", "StraightPlanner"]
