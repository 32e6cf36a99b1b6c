# One rigid part of the articulated body model (paper Figure 5).
#
# The local frame of a part: origin at the part's centroid; axes ordered by ascending extent, so
# the z axis is the part's long axis (paper section 3). For limbs z points from the distal joint
# towards the proximal one (the shoulder / elbow / hip / knee joint lies at +l_z on it); for the
# head z points away from the neck; for the torso z points from the hips towards the neck,
# y towards the person's left, x forward (out of the chest).

# Part ids (also used as voxel labels in VoxelGrid.labels). The paper's indices are given after
# each name: 0 torso, 1 head, 2 upper arms, 3 thighs, 4 lower arms, 5 calves.
uint8 PART_TORSO = 0              # paper 0
uint8 PART_HEAD = 1               # paper 1
uint8 PART_UPPER_ARM_LEFT = 2     # paper 2a
uint8 PART_UPPER_ARM_RIGHT = 3    # paper 2b
uint8 PART_LOWER_ARM_LEFT = 4     # paper 4a
uint8 PART_LOWER_ARM_RIGHT = 5    # paper 4b
uint8 PART_THIGH_LEFT = 6         # paper 3a
uint8 PART_THIGH_RIGHT = 7        # paper 3b
uint8 PART_CALF_LEFT = 8          # paper 5a
uint8 PART_CALF_RIGHT = 9         # paper 5b
# Coarser parts of the multilevel body model (paper section 6): a whole arm or leg as one part,
# and at the coarsest level one blob for torso and limbs together.
uint8 PART_ARM_LEFT = 10
uint8 PART_ARM_RIGHT = 11
uint8 PART_LEG_LEFT = 12
uint8 PART_LEG_RIGHT = 13
uint8 PART_BODY = 14

uint8 SHAPE_ELLIPSOID = 0         # l_i = sqrt(5) sigma_i under a uniform voxel distribution
uint8 SHAPE_CYLINDER = 1          # l = 2 sigma (base), sqrt(3) sigma (height, along z)

string name                       # torso, head, upper_arm_left, ... (contract section 4)
uint8 id                          # PART_* above
uint8 shape                       # SHAPE_* above

geometry_msgs/Pose pose           # centroid and orientation of the local frame, world frame
geometry_msgs/Vector3 half_lengths  # l_i along the local x, y, z axes, metres

uint32 voxel_count                # voxels labelled to this part in this frame (0: not measured)
bool measured                     # true when this frame's voxels measured the part (else predicted)

# Diagonal of the filter's covariance for this part: centroid x, y, z (m^2, world), orientation
# as small rotations about the local x, y, z axes (rad^2), half-lengths l_x, l_y, l_z (m^2).
# All zeros when no filter estimate exists (for instance a raw acquisition measurement).
float64[9] covariance_diagonal
