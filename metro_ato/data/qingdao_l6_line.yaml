# Qingdao Metro Line 6, Zhuomashan -> Heluobu interval.
# Source: Wang X., Xiao Z., Chen M., Sun P., Wang Q., Feng X., "Energy-Efficient Speed Profile
# Optimization and Sliding Mode Speed Tracking for Metros", Energies 2020, 13(22), 6093,
# https://doi.org/10.3390/en13226093, Table 4 (ramps) and Table 5 (speed limits).
# Format: docs in README.md ("Line and train files"). Sections are [from, to) in metres.
format: metro_ato.line/1
name: Qingdao Metro Line 6
source: Wang et al., Energies 2020, 13, 6093, Tables 4-5
units:
  position: m
  speed: km/h
  gradient: permille
length: 2045
stations:
  - {name: Zhuomashan, position: 0}
  - {name: Heluobu, position: 2045}
gradients:            # per mille, positive uphill in the direction of travel (Table 4)
  - {from: 0, to: 97, value: 0}
  - {from: 97, to: 377, value: 2.357}
  - {from: 377, to: 1087, value: 10}
  - {from: 1087, to: 1926, value: 17.682}
  - {from: 1926, to: 2045, value: 0}
speed_limits:         # Table 5; it stops at 2030 m, the last 15 m keep 65 km/h
  - {from: 0, to: 175, value: 60}
  - {from: 175, to: 900, value: 80}
  - {from: 900, to: 1831, value: 70}
  - {from: 1831, to: 2045, value: 65}
