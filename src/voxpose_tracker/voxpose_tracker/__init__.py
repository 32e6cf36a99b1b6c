"""Voxels -> body pose: model acquisition (paper section 3) and EKF tracking (section 4)."""
