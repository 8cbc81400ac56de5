"""The two-level goal-producing agent and its learners."""
