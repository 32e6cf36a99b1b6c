# Real footage without a frame of the empty scene (docs/real-footage.md):
#   voxpose process --bag BAG --rig RIG.yaml --out OUT --params ros2_ws/config/real_footage.yaml
# No background model can be learned from such footage: each camera's segmentation runs the learned
# person model instead (BlazePose: the person's silhouette and 2D keypoints, nothing to train), and
# the tracker is the whole-body fit to the hull, the silhouettes and each camera's keypoints.
/**/segmentation:
  ros__parameters:
    method: person          # horprasert | opencv_mog2 | learned | person; person also publishes /<camera>/keypoints
/tracker:
  ros__parameters:
    method: fit             # ekf | paper | fit (read-only)
    silhouettes: true       # fit the silhouettes each grid was carved from as well as the hull
    keypoints: true         # and the person model's keypoints of the same images
