# 5 azimuths x 4 elevation levels = 20 views (the paper's RGB sphere; its depth sphere used 7 x 4)
setup: sphere
azimuths: 5
elevations: 4
