# A voxel occupancy grid: the "3D silhouette" of the person (paper section 2).
#
# Geometry: voxel (i, j, k) is the axis-aligned cube whose minimum corner is
#   origin + voxel_size * (i, j, k)
# and whose centre is origin + voxel_size * (i + 0.5, j + 0.5, k + 0.5), in header.frame_id
# (REP 103: metres, z up), with 0 <= i < size_x, 0 <= j < size_y, 0 <= k < size_z.
#
# Flat index: n = i + size_x * (j + size_y * k)   (x fastest, then y, then z).
#
# Occupancy encoding ENCODING_PACKED_BITS: occupancy holds ceil(size_x*size_y*size_z / 8) bytes;
# voxel n is occupied when bit (n % 8) of byte (n / 8) is set, least significant bit first
# (numpy: np.unpackbits(occupancy, bitorder="little")[:n_voxels]).
#
# Surface voxels (used by the head's crust template, paper section 3): an occupied voxel is a
# surface voxel when at least one of its six face neighbours is empty or outside the grid.
# They are not sent; voxpose_common.voxel_conversions.surface_voxels() computes them.

uint8 ENCODING_PACKED_BITS = 0

# Value of labels[] for an occupied voxel that belongs to no body part.
uint8 LABEL_UNLABELLED = 255

std_msgs/Header header          # stamp of the silhouette set; frame_id = the rig's frame_id

geometry_msgs/Point origin      # minimum corner of voxel (0, 0, 0), metres
float32 voxel_size              # edge length of a voxel, metres (default 0.05)
uint32 size_x
uint32 size_y
uint32 size_z

uint8 encoding                  # ENCODING_* above
uint8[] occupancy               # see the encoding above
uint32 occupied_count           # number of occupied voxels

# Optional per-voxel labels: empty, or one entry per occupied voxel in increasing flat index;
# the value is a BodyPart.PART_* id or LABEL_UNLABELLED.
uint8[] labels

# The cameras whose silhouettes were carved into this grid. A voxel is occupied when its centre
# projects inside the silhouette of every camera listed here. When fewer than cameras_expected
# are listed, the grid was carved from the remaining cameras (k-of-N carving, min_cameras).
string[] cameras_used
uint8 cameras_expected

# The stamp of each camera's silhouette carved into this grid, in the order of cameras_used: which
# silhouettes of each camera the grid came from. Empty from a producer that does not say; then
# every silhouette carries the header's stamp.
builtin_interfaces/Time[] camera_stamps
