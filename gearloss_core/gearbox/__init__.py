"""Transmission data, geometry, lubricant and the validity contract (the bottom layer: no physics)."""
