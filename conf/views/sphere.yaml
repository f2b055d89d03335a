# 7 azimuths x 4 elevation levels = 28 views (the paper's best depth sphere)
setup: sphere
azimuths: 7
elevations: 4
