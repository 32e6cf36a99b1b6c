# Parameters for every voxpose node (ros2 --params-file / voxpose process --params), at the
# defaults: the person model's keypoints and the whole-body fit (README: Status and limits).
# "/**" matches every node in every namespace; per-node sections may follow. The paper's
# pipeline (Horprasert + the EKF tracker) is paper.yaml beside this file.
/**:
  ros__parameters:
    training_frames: 20     # method auto: frames of the empty scene learned from, when the cameras start on one
/**/segmentation:
  ros__parameters:
    method: auto            # auto | horprasert | opencv_mog2 | learned | person; auto and person also publish /<camera>/keypoints
/carving:
  ros__parameters:
    voxel_size: 0.05
    min_cameras: 0          # 0: all cameras of the rig; N-1 keeps carving when one camera stalls
/tracker:
  ros__parameters:
    method: fit             # fit | ekf | paper (read-only); the node declares that method's parameters only
    silhouettes: true       # fit the silhouettes each grid was carved from too (rig_file comes from process / launch)
    keypoints: true         # and each camera's keypoints of the same images, where the camera sends them
    fit_tracker:            # voxpose_tracker.fit.params.FitTrackerParams
      headings: 8
      min_coverage: 0.95
    fit:                    # voxpose_tracker.fit.params.FitParams
      inside_tol: 0.4
    acquisition:            # voxpose_tracker.head.HeadParams: the crust template
      min_head_score: 0.15
