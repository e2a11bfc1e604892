"""The specification: which LTL formula a run must satisfy, checked against the workspace."""
