"""Evaluation: clustering metrics, ground-truth AUROC and importance baselines."""
