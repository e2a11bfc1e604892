"""Continuous paths out of a discrete plan: waypoints, and their checks against the site."""
