"""Closed-loop control of the aerial robots."""
