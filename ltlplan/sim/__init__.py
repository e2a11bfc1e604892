"""The closed loop: the unicycle, its flight along a plan, and the check of what it flew."""
