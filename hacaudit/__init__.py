"""hacaudit: goal-based explanations for deep RL agents.

Train a two-level HAC-General agent (with a teacher), record every step, goal,
hindsight relabelling and plan into MCAP, and audit the agent from the log.
"""

from hacaudit import numerics

numerics.pin()  # before anything imports torch: see hacaudit/numerics.py

__version__ = "0.1.0"
