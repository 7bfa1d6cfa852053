"""Runs of the study's scenarios from the settings files, and their reference trajectories."""
