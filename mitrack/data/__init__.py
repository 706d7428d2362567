"""Datasets: the dataset folder and its stage plan, motions and presets, and synthesis of
datasets with known truth."""
