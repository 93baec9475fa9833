"""The AVD-style discrete viewpoint-graph backend (id ``graph``).

``viewgraph`` (nodes, views, the forward rule), ``lattice`` (nodes on a NavGrid), ``build``
(pre-rendering another backend's scene), ``avd`` (real Active Vision Dataset scans), ``cache``
(the HDF5 scene cache and ``explore scenes build``), ``objects`` (per-view boxes and the AVD
visitation rule), ``noise`` (``depth-avd``) and ``backend`` (the SceneBackend); ``plugin``
registers them.
"""
