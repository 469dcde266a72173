"""Simulation: track geometry, pure vehicle dynamics, the PyBullet world and obstacles.

No Gymnasium, no torch, no learners: this layer is usable (and tested) alone.
"""
