"""Environments: one module per built-in env (listed in :mod:`hacaudit.envs.registry`),
the goal spaces of gymnasium envs, and the goal arithmetic."""
