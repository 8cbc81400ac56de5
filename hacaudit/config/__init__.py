"""A run's configuration: frozen, typed, saved whole into every log and checkpoint.

One module per job: :mod:`~hacaudit.config.train` (TrainConfig and its parts, the
per-env defaults and presets, ``--set``), :mod:`~hacaudit.config.eval` (the evaluation's
schedule and the bars of a solved run), :mod:`~hacaudit.config.data` (configs as plain
data and back, checked key by key), :mod:`~hacaudit.config.files` (TOML or JSON files in,
TOML out) and :mod:`~hacaudit.config.saved` (configs saved by older versions, read as
their runs ran). The public names of all five are exported here.

Logs and checkpoints hold a config as JSON of its fields (``TrainConfig.to_json``), not
pickled classes: no saved file names a config module, so the files that older versions
wrote (when these were ``hacaudit/config_*.py``) load as before.
"""

from hacaudit.config.data import from_dict, merge_tables, to_dict
from hacaudit.config.eval import EvalConfig
from hacaudit.config.files import config_from_data, load_config_file, to_toml
from hacaudit.config.saved import as_saved
from hacaudit.config.train import (
    BUDGET_FIELDS,
    LEAD_FREE,
    MAX_SEED,
    TOP_LEVEL_TERMS,
    HACConfig,
    LearnerConfig,
    PlanConfig,
    TrainConfig,
    config_for_env,
    with_env_defaults,
    with_preset,
    with_settings,
)

__all__ = [
    "BUDGET_FIELDS", "LEAD_FREE", "MAX_SEED", "TOP_LEVEL_TERMS",
    "EvalConfig", "HACConfig", "LearnerConfig", "PlanConfig", "TrainConfig",
    "as_saved", "config_for_env", "config_from_data", "from_dict", "load_config_file",
    "merge_tables", "to_dict", "to_toml", "with_env_defaults", "with_preset", "with_settings",
]
