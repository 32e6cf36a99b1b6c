# The articulated pose of one person, estimated from one voxel grid (contract section 4).

uint8 STATE_NO_PERSON = 0         # no person in view (no or too few occupied voxels)
uint8 STATE_INITIALIZING = 1      # model acquisition / first-frame adjustment (paper sections 3, 4)
uint8 STATE_TRACKING = 2          # tracked by the extended Kalman filter
uint8 STATE_LOST = 3              # the model does not explain the voxels: frame skipped

# Detail of a body region in the multilevel body model (paper section 6).
uint8 LEVEL_NONE = 0              # region not estimated
uint8 LEVEL_COARSE = 1            # merged into one blob with the torso
uint8 LEVEL_INTERMEDIATE = 2      # one part for the whole limb (arm_left, leg_right, ...)
uint8 LEVEL_FULL = 3              # two parts (upper arm + lower arm, thigh + calf)

std_msgs/Header header            # stamp of the frame set; frame_id = the rig's frame_id
uint8 tracking_state              # STATE_* above

voxpose_msgs/BodyPart[] parts     # only the parts estimated in this frame

# Anatomical joint centres in the world frame, metres; only those estimated in this frame.
# Names: head, neck, shoulder_left, shoulder_right, elbow_left, elbow_right, wrist_left,
# wrist_right, hip_left, hip_right, knee_left, knee_right, ankle_left, ankle_right.
string[] joint_names
geometry_msgs/Point[] joint_positions

# Regions of the multilevel model and their levels, index for index:
# region names: arm_left, arm_right, leg_left, leg_right.
string[] region_names
uint8[] region_levels             # LEVEL_* above

# Diagnostics.
float32 head_score                # crust template score: surface voxels inside the crust / crust voxels
uint32 voxel_count                # occupied voxels in the grid
float32 unexplained_fraction      # occupied voxels farther than the gate from every part
uint8 cameras_used                # cameras carved into this frame's grid
