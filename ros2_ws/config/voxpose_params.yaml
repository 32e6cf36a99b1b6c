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
    method: ekf             # ekf (the paper's tracker) | fit (whole-body skeleton fit); read-only
    silhouettes: true       # method fit: fit the silhouettes too (rig_file comes from voxpose process / launch)
    fit_tracker:            # voxpose_tracker.fit_tracker.FitTrackerParams (method fit)
      headings: 8
      limb_search: false
    fit:                    # voxpose_tracker.skeleton_fit.FitParams (method fit)
      inside_tol: 0.4
    tracker:                # voxpose_tracker.tracker.TrackerParams (README: tracker parameters)
      min_voxels: 20
      multilevel: true
      verify_nis: 0.12
    acquisition:
      min_head_score: 0.15
    noise:
      r_centroid: 0.045
