"""Scenario and sweep loading, runners, results store, figures and regression checks."""
