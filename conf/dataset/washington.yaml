# Washington RGB-D Object Dataset point clouds: <root>/<category>/<category>_<instance>/*.pcd
name: washington
root: ???
frame_stride: 5
