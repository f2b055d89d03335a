# Restaurant Object Dataset: <root>/<category>/*.pcd
name: restaurant
root: ???
