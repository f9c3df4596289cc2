"""Rendering and plots."""
