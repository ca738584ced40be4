"""Scenarios, MCAP recording, summaries, plots, replay and sweeps of fxts (used by launch.py)."""
