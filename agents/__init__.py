"""Agents for DoubleWell-v0: SB3 training, classical controllers, evaluation, CLI."""
