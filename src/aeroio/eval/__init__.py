"""Evaluation: metrics, tables, plots and reports."""
