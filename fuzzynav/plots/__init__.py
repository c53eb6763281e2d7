"""Figures, kept out of the core's import path: each module imports matplotlib itself."""
