# NREL GRC 750 kW drivetrain: rotor, main shaft, planetary stage, intermediate and high-speed
# parallel stages, generator - three gear stages with their own mesh frequencies, driven by one
# input (rotor) speed. The stages are those of grc750_planetary.yaml, grc750_intermediate.yaml
# and grc750_high_speed.yaml (their headers say what is PUBLISHED and what is ASSUMED); here
# the reflected "upstream"/"downstream" lumps of the stage files are replaced by the real
# neighbours.
# PUBLISHED: tooth counts (sun 21, planet 39, ring 99, 3 planets; intermediate 82 / 23;
#   high-speed 88 / 22), modules, pressure and helix angles; rated 750 kW at 22.1 rpm
#   (2.314 rad/s). Hence the mesh frequencies per carrier (rotor) speed, from the kinematics:
#   99 : 468.57 : 1792.80.
# ASSUMED: every inertia not a gear, the shaft stiffnesses (sun shaft 1.0e7 as in the
#   planetary file; intermediate shaft 2.0e7 as in both parallel files; high-speed shaft
#   1.5e6; main shaft 1.5e8), the rotor inertia (3.0e5, a 48 m class rotor), the generator
#   inertia (25), the damping (stiffness proportional, beta 2e-6, as the stage files) and the
#   input's operating range (0.5..2.6 rad/s rotor speed).
name: GRC 750 kW drivetrain (3 stages; assumed inertias, shafts and damping)
planetary:
  name: grc
  stage: planetary
  planets: 3
  sun:     {teeth: 21, base_radius_m: 0.0994184, inertia_kg_m2: 0.353}
  planet:  {teeth: 39, base_radius_m: 0.1846342, inertia_kg_m2: 4.20, mass_kg: 217.0}
  ring:    {teeth: 99, base_radius_m: 0.4686867, fixed: true}
  carrier: {inertia_kg_m2: 60.0, radius_m: 0.30259}
  ring_sun_phase: 0.0
  sun_planet:
    stiffness:
      kind: fourier
      mean_N_per_m: 4.2678e9
      harmonics_N_per_m: [[2.3471e7, 3.8359e7], [-7.424e6, 1.4522e7], [6.577e6, -5.04e5]]
  ring_planet:
    stiffness:
      kind: fourier
      mean_N_per_m: 4.6946e9
      harmonics_N_per_m: [[2.5267e7, 1.2399e7], [1.3726e7, 1.7744e7], [2.929e6, 1.4289e7]]
dofs:
  - {name: rotor, inertia_kg_m2: 3.0e5}          # assumed
  - {name: int.wheel, inertia_kg_m2: 40.06}      # z = 82, solid disc at the pitch radius
  - {name: int.pinion, inertia_kg_m2: 0.248}     # z = 23
  - {name: hs.wheel, inertia_kg_m2: 5.54}        # z = 88
  - {name: hs.pinion, inertia_kg_m2: 0.0217}     # z = 22
  - {name: generator, inertia_kg_m2: 25.0}       # assumed
shafts:
  - {name: main shaft, between: [rotor, grc.carrier], stiffness_N_m_per_rad: 1.5e8}
  - {name: sun shaft, between: [grc.sun, int.wheel], stiffness_N_m_per_rad: 1.0e7}
  - {name: intermediate shaft, between: [int.pinion, hs.wheel], stiffness_N_m_per_rad: 2.0e7}
  - {name: high-speed shaft, between: [hs.pinion, generator], stiffness_N_m_per_rad: 1.5e6}
meshes:
  - name: intermediate stage
    stage: intermediate
    wheel:  {dof: int.wheel}
    pinion: {dof: int.pinion}
    gear_data:
      module_mm: 8.25
      pressure_angle_deg: 20.0
      helix_angle_deg: 14.0
      pinion_torque_N_m: 15900.0
      pinion: {teeth: 23, face_width_mm: 220.0, bore_radius_mm: 50.0}
      wheel:  {teeth: 82, face_width_mm: 220.0, bore_radius_mm: 100.0}
    stiffness: {kind: gear_data, scale_to: iso}
  - name: high-speed stage
    stage: high_speed
    wheel:  {dof: hs.wheel}
    pinion: {dof: hs.pinion}
    gear_data:
      module_mm: 5.0
      pressure_angle_deg: 20.0
      helix_angle_deg: 14.0
      pinion_torque_N_m: 3980.0
      pinion: {teeth: 22, face_width_mm: 170.0, bore_radius_mm: 30.0}
      wheel:  {teeth: 88, face_width_mm: 170.0, bore_radius_mm: 60.0}
    stiffness: {kind: gear_data, scale_to: iso}
damping: {kind: stiffness_proportional, beta_s: 2.0e-6}
load_N_m: {}
input: {dof: rotor, nominal_rad_s: 2.314, range_rad_s: [0.5, 2.6]}
