# 20 views around Z, elevated by 30 degrees (the paper's best depth orbit)
setup: orbit
azimuths: 20
elevation_deg: 30.0
