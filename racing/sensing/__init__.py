"""What a car senses: camera settings, the PyBullet and fast cameras, raster kernels,
and the privileged feature vector of the "god camera".
"""
