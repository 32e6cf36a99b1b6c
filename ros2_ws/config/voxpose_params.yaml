# Parameters for every voxpose node (ros2 --params-file / voxpose process --params).
# "/**" matches every node in every namespace; per-node sections may follow.
/**:
  ros__parameters:
    training_frames: 20
/carving:
  ros__parameters:
    voxel_size: 0.05
    min_cameras: 0          # 0: all cameras of the rig; N-1 keeps carving when one camera stalls
/tracker:
  ros__parameters:
    method: ekf             # ekf | paper | fit (read-only); the node declares that method's parameters only
    tracker:                # voxpose_tracker.ekf.params.EkfParams (ekf, paper)
      min_voxels: 20
      multilevel: true
      verify_nis: 0.12
    acquisition:            # voxpose_tracker.ekf.acquisition.AcquisitionParams
      min_head_score: 0.15
    noise:                  # voxpose_tracker.ekf.filter.NoiseParams
      r_centroid: 0.045
