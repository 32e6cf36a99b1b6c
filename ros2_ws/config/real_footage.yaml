# Real footage without a frame of the empty scene (docs/real-footage.md): the defaults do it, and
# this file only spells them out (kept for the commands that name it):
#   voxpose process --bag BAG --rig RIG.yaml --out OUT [--params ros2_ws/config/real_footage.yaml]
# Each camera's segmentation (method auto) sees a person from the first frame and so takes the
# person model's silhouettes as well as its 2D keypoints; the tracker is the whole-body fit to the
# hull, the silhouettes and each camera's keypoints.
/**/segmentation:
  ros__parameters:
    method: auto            # auto | horprasert | opencv_mog2 | learned | person; auto and person also publish /<camera>/keypoints
/tracker:
  ros__parameters:
    method: fit             # fit | ekf | paper (read-only)
    silhouettes: true       # fit the silhouettes each grid was carved from as well as the hull
    keypoints: true         # and the person model's keypoints of the same images
