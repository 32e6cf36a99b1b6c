"""Silhouettes -> voxels: synchronized silhouettes carved into a voxel occupancy grid. Import the
modules named here."""

__all__ = [
    "carve",  # lookup-table carving (paper section 2, eq. 2)
    "inputs",  # run-time extrinsics and CameraInfo, checked
    "lookup_table",  # sensor plane -> pixels (eq. 1)
    "node",  # carving_node
    "sync",  # approximate-time sets of the cameras' silhouettes
    "volume",  # whether a carved person touches the capture volume's faces
]
