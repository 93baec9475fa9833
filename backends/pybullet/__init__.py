"""The PyBullet scene backend: seeded procedural houses, mesh scans, TinyRenderer/EGL rendering.

Importing this package is cheap; ``backends.pybullet.backend.PyBulletBackend`` is the backend
(registered as ``pybullet`` by ``backends.pybullet.plugin``).
"""
