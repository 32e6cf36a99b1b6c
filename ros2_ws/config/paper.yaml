# The paper's pipeline (Mikić, Trivedi, Hunter and Cosman, CVPR 2001), as a named configuration:
#   voxpose process --bag BAG --rig RIG.yaml --out OUT --params ros2_ws/config/paper.yaml
# Each camera's segmentation learns the empty scene from the first frames (Horprasert's background
# model: the recording or the cameras must start without the person), and the tracker is the
# paper's: crust-template head, torso and limbs grown from it, the EKF, Mahalanobis labelling
# (`ekf`: with the multilevel model and the corrections; `paper`: the paper's tracker alone).
/**:
  ros__parameters:
    training_frames: 20
/**/segmentation:
  ros__parameters:
    method: horprasert      # auto | horprasert | opencv_mog2 | learned | person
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
