"""Event sinks beside the MCAP recorder: TensorBoard scalars (:mod:`~hacaudit.sinks.tensorboard`).

The other live sinks sit with what they draw on: the progress bar in the command layer,
the live Rerun stream in :mod:`hacaudit.viz.live`.
"""
