"""PyBullet, imported once with its build banner kept off the user's terminal."""

from racing.sim.quiet import quiet_native_output

# PyBullet's C extension prints a build banner on import; whoever imports it first
# through here keeps it quiet for everyone.
with quiet_native_output():
    import pybullet
    from pybullet_utils.bullet_client import BulletClient

__all__ = ["BulletClient", "pybullet"]
