"""The files of a run folder: what ``train`` writes there and the audit reads, named once.

``hacaudit.runs`` (which trains) and ``hacaudit.audit.runs`` (which reads finished runs
without importing the training code) both take the names from here.
"""

TRAIN_LOG = "train.mcap"  #: the training log (every step, goal and in-training evaluation)
EVAL_LOG = "eval.mcap"  #: the final deterministic evaluation of the checkpoint, with a plan at every step
#: the checkpoint evaluated again on held-out env seeds 2**31 + i, which neither training
#: nor its evaluations used (``eval.held_out_episodes``, or ``hacaudit eval CKPT
#: --seed-offset 2147483648 --out RUN/held_out.mcap``)
HELD_OUT_LOG = "held_out.mcap"
CHECKPOINT = "checkpoint.pt"  #: the agent's weights and config

__all__ = ["CHECKPOINT", "EVAL_LOG", "HELD_OUT_LOG", "TRAIN_LOG"]
