"""Silhouettes -> voxels: synchronized silhouettes carved into a voxel occupancy grid."""
