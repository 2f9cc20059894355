"""Datasets: Minari storage, random and expert data, imports, and the demonstrations a run uses."""
