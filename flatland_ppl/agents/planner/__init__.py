"""The hierarchical planner: symbolic sub-goals (A*) over a physics-based motion planner (MCTS)."""
