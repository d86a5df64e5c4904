# Qingdao Metro Line 6 train, 6 cars, AW2 load.
# Source: Wang et al., Energies 2020, 13(22), 6093, https://doi.org/10.3390/en13226093:
# Table 3 (mass, length, Davis coefficients), Eq. 2 (traction) and Eq. 4 (braking), signs as
# restored in docs/MODEL.md (continuous to about 1.4 % at 51.5 and 77 km/h).
# The paper gives neither the rotary mass coefficient nor the emergency-brake figures: the
# values below are documented choices (docs/MODEL.md).
format: metro_ato.train/1
name: Qingdao Metro Line 6 B-type, 6 cars, AW2
source: Wang et al., Energies 2020, 13, 6093, Table 3, Eq. 2 and 4
units:
  mass: t
  length: m
  force: kN
  speed: km/h
  acceleration: m/s^2
  time: s
  power: kW
mass: 339.6
rotary_mass_factor: 0.08
length: 120
max_speed: 90
davis: {r1: 9.067, r2: 0.0, r3: 0.001334}   # R_b = r1 + r2 v + r3 v^2 (Eq. 6)
traction:                                   # F_t,max(v), Eq. 2; coefficients ascending in v
  type: piecewise_polynomial
  pieces:
    - {from: 0, to: 51.5, coefficients: [203]}
    - {from: 51.5, to: 90, coefficients: [1343, -42.12, 0.49, -0.002]}
braking:                                    # F_b,max(v), Eq. 4
  type: piecewise_polynomial
  pieces:
    - {from: 0, to: 77, coefficients: [166]}
    - {from: 77, to: 90, coefficients: [1300, -25.07, 0.134]}
emergency_brake:                            # EBI stages (Sec. 4.1, Fig. 7)
  deceleration: 1.0        # guaranteed emergency deceleration
  traction_cutoff: 1.0     # stage 1: transmission delay + traction cut-off (full traction)
  brake_build_up: 1.0      # stage 2: brake build-up (coasting)
# Electrical side (docs/MODEL.md, "Energy at the meter"; the paper gives none of it): the
# efficiencies are those TTOBench gives for its Chinese metro train (CN_Beijing_Subway,
# data/ttobench/trains/CN_Beijing_Subway.json: traction 70 %, regenerative brake 80 %); the
# fade-out speed and the auxiliary power (HVAC, lighting, compressors of 6 cars, a
# warm-season average of 30 kW per car) are documented choices, not measured figures.
electrical:
  traction_efficiency: 0.70
  regeneration_efficiency: 0.80
  fade_speed: 5            # km/h: the electric brake fades out below, friction takes over
  auxiliary_power: 180     # kW
  receptivity: 1.0         # share of the regenerated energy the supply absorbs
