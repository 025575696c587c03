"""Figures (matplotlib, headless): each function writes a PNG and the CSV of its data."""
