# Parameters for every voxpose node (ros2 --params-file / voxpose process --params).
# "/**" matches every node in every namespace; per-node sections may follow.
/**:
  ros__parameters:
    training_frames: 20
/carving:
  ros__parameters:
    voxel_size: 0.05
/tracker:
  ros__parameters:
    min_voxels: 20
