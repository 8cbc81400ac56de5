"""The files of a run folder: what ``train`` writes there and the audit reads, named once.

``hacaudit.runs`` (which trains) and ``hacaudit.audit.results.runs`` (which reads finished runs
without importing the training code) both take the names from here.
"""

TRAIN_LOG = "train.mcap"  #: the training log (every step, goal and in-training evaluation)
EVAL_LOG = "eval.mcap"  #: the final deterministic evaluation of the checkpoint, with a plan at every step
#: the checkpoint evaluated again on held-out env seeds 2**31 + i, which neither training
#: nor its evaluations used (``eval.held_out_episodes``, or ``hacaudit eval CKPT
#: --seed-offset 2147483648 --out RUN/held_out.mcap``)
HELD_OUT_LOG = "held_out.mcap"
CHECKPOINT = "checkpoint.pt"  #: the agent's weights and config
#: Suffix of a log's companion probe log (``hacaudit probe``): ``eval.mcap`` -> ``eval.probe.mcap``.
PROBE_SUFFIX = ".probe.mcap"
#: the probe of eval.mcap (``eval.probe_samples``, or ``hacaudit probe CKPT RUN/eval.mcap``)
EVAL_PROBE_LOG = EVAL_LOG.removesuffix(".mcap") + PROBE_SUFFIX


def ended_at(step: int) -> str:
    """The subfolder of a run folder that keeps the run's outputs as they were when it ended
    at env step ``step``, before its budget was raised (``hacaudit train --resume RUN --steps N``)."""
    return f"ended-at-{step}"


__all__ = ["CHECKPOINT", "EVAL_LOG", "EVAL_PROBE_LOG", "HELD_OUT_LOG", "PROBE_SUFFIX", "TRAIN_LOG", "ended_at"]
