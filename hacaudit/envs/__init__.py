"""Environments: goal spaces of gymnasium envs and the goal arithmetic."""
