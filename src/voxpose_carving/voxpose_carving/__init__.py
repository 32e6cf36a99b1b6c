"""Silhouettes -> voxels: synchronized silhouettes carved into a voxel occupancy grid. Import the
modules named here."""

__all__ = [
    "carve",  # lookup-table carving (paper section 2, eq. 2)
    "lookup_table",  # sensor plane -> pixels (eq. 1)
    "node",  # carving_node
    "sync",  # approximate-time sets of the cameras' silhouettes
    "volume",  # the capture volume
]
