"""Evaluation: trajectory sets, metrics, tables, plots and the linear probe (cm-eval)."""
