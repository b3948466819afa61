"""Diagnostics and paper figures for the double-well oscillator (uses dwo_env, no env objects in hot loops)."""
