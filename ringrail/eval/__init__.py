"""Evaluation: rollouts, metrics, plots, videos, reports and the 2-D study."""
