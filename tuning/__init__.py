"""Gradient-based tuners on top of jflex (optax)."""
