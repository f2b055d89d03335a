# 12 views around Z, elevated by 30 degrees (the paper's RGB orbit; its depth orbit used 20)
setup: orbit
azimuths: 12
elevation_deg: 30.0
