# 4 azimuths x 3 elevation levels (-60, 0, 60 degrees) = 12 views, as many as the orbit, so the
# two setups differ only in where the cameras sit (the paper's best: 7 x 4 depth, 5 x 4 RGB)
setup: sphere
azimuths: 4
elevations: 3
