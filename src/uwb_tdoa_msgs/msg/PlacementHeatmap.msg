# RMSE-bound heatmap of an anchor layout: square cells on a plane at one height.
# values are row-major: index = row * columns + column, row along +y, column along +x.
std_msgs/Header header     # frame of the environment (and of the anchors)
float64 origin_x           # m: corner of cell (0, 0) (its minimum x and y)
float64 origin_y           # m
float64 height             # m: z of the plane
float64 resolution         # m: cell edge
uint32 columns             # cells along x
uint32 rows                # cells along y
float32[] values           # m: RMSE bound per cell; NaN outside rooms or inside obstacles, +Inf unobservable
