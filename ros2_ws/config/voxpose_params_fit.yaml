# The whole-body fit as the tracker (voxpose process --params ros2_ws/config/voxpose_params_fit.yaml).
/tracker:
  ros__parameters:
    method: fit
    silhouettes: true       # fit the silhouettes each grid was carved from too (rig_file comes from process / launch)
    fit_tracker:            # voxpose_tracker.fit.params.FitTrackerParams
      headings: 8
      min_coverage: 0.95
    fit:                    # voxpose_tracker.fit.params.FitParams
      inside_tol: 0.4
    acquisition:            # voxpose_tracker.head.HeadParams: the crust template
      min_head_score: 0.15
