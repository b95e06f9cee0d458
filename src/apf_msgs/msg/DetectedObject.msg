# One object seen by the camera: a vertical cylinder standing on the floor.

uint8 TARGET=0
uint8 OBSTACLE=1

# TARGET (red) or OBSTACLE (green).
uint8 kind

# Centre of the object's footprint on the floor [m], in the frame of the enclosing header.
geometry_msgs/Point position

# Radius of the footprint [m].
float32 radius

# Detection confidence, 0 (none) to 1 (certain).
float32 confidence

# Blob centroid in the image [px]: x = u (column), y = v (row), z unused (0).
geometry_msgs/Point pixel

# Blob area in the image [px^2].
float32 area_px

# True when the blob touches the image border, so part of the object may be out of view.
bool truncated

# How position and radius were recovered from the image (the detector's fit).
uint8 FIT_FULL=0        # both silhouette edges and the base seen: position and radius measured
uint8 FIT_ONE_SIDE=1    # one edge and the base arc
uint8 FIT_EDGES=2       # both edges, base hidden: bearing and angular size measured, radius is the
                        # detector's prior, so the true range scales with the true radius
uint8 FIT_BASE_POINT=3  # nearest visible base point, radius is the detector's prior
uint8 fit
