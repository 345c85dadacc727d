"""Figures and the PDF evaluation report."""
