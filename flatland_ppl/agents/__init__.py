"""The agents: goals and their costs (``goals``), the hierarchical planner (``planner/``: symbolic A*
sub-goals over an MCTS motion planner on the physics), episodes of planning agents (``episodes``),
scripted stand-ins (``scripted``) and the stimulus generator (``generator``).

Imports the physics and the ground floor (``errors``, ``vocabulary``, ``settings``) only.
"""
