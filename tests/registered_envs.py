"""A module that registers an env with gymnasium when imported: ``registered_envs:PointMassReg-v0``."""

import gymnasium

if "PointMassReg-v0" not in gymnasium.registry:
    gymnasium.register("PointMassReg-v0", entry_point="fake_envs:make_env", kwargs={"max_steps": 30})
