# A person's 2D keypoints in one camera's image, from a learned person model (segmentation
# `method: person`: MediaPipe's BlazePose), published per camera on /<camera>/keypoints.
#
# The arrays names, u, v and confidence have one entry per keypoint, in the same order (the
# model's: BlazePose gives MediaPipe Pose's 33 landmarks, nose first, right_foot_index last).
# All four are empty, and score is 0, when the model found no person in the frame.
#
# Pixel coordinates are those of the rig's image of the camera (the image the message's header
# names): u to the right, v down, (0, 0) the centre of the top-left pixel, as OpenCV and the rig's
# camera models project. A keypoint the model places outside the image keeps its coordinates
# (they can be negative or past the width or height); its confidence says how far to trust it.

std_msgs/Header header          # the image's header: its stamp and the camera's optical frame

string[] names                  # keypoint names, e.g. MediaPipe Pose's: nose, left_eye_inner, ...,
                                # right_foot_index ("left" is the person's left)
float32[] u                     # column of each keypoint, px (x right)
float32[] v                     # row of each keypoint, px (y down)
float32[] confidence            # 0 to 1: how likely the keypoint is both in view and where given
                                # (BlazePose: its visibility times its presence, both probabilities)
float32 score                   # 0 to 1: how likely a person is in the frame at all (BlazePose's pose
                                # presence); 0 when none was found
string model                    # the model that gave the keypoints, e.g. "blazepose_full"
