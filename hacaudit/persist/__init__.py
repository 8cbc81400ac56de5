"""What a run saves besides its logs: checkpoints (:mod:`~hacaudit.persist.checkpoint`) and
resume states (:mod:`~hacaudit.persist.resume_state`), both loaded weights-only."""
