"""Synthesis of plans on the product: the optimal accepting lasso."""
