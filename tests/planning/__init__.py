"""Tests of the MPPI stroke planner: actions, the optimiser, the cost and the planner."""
