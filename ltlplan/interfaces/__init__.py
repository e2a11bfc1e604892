"""Wrappers of the external tools; each tool is known to one module only."""
