"""Metrics, benchmark runners and reports."""
