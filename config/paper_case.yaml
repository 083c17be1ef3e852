# Reconstructed paper case: Pedersen, Santos & Hede (2010), MSSP 24, 1495-1508, Table 1 / Fig. 4.
# Published: teeth 95/22, module 8 mm, pressure angle 20 deg, face widths 215/225 mm, torques,
# mean mesh stiffness 26.66 N/(mm um), contact ratio 1.67, nominal mesh frequency 1357.59 rad/s.
# NOT published, reconstructed so that Table 2 (0, 399, 585, 3216 Hz) is reproduced:
# inertias J1..J4, shaft stiffnesses k1, k2, the damping, and the stiffness curve (here a
# rectangular single/double-contact wave with the published mean and contact ratio).
name: Pedersen-Santos-Hede 2010 intermediate stage (reconstructed)
dofs:
  - {name: J1, inertia_kg_m2: 10.0}     # rotor side of the wheel shaft
  - {name: J2, inertia_kg_m2: 55.28}    # wheel, z = 95 (solid steel disc at pitch radius)
  - {name: J3, inertia_kg_m2: 0.1664}   # pinion, z = 22 (solid steel disc at pitch radius)
  - {name: J4, inertia_kg_m2: 6.026}    # generator side of the pinion shaft
shafts:
  - {name: k1, between: [J1, J2], stiffness_N_m_per_rad: 1.000e8}
  - {name: k2, between: [J3, J4], stiffness_N_m_per_rad: 2.712e7}
meshes:
  - name: intermediate stage
    wheel:  {dof: J2, teeth: 95, base_radius_m: 0.357083}
    pinion: {dof: J3, teeth: 22, base_radius_m: 0.082693}
    face_width_mm: 215
    phase_rad: 0.0
    stiffness:
      kind: rectangular
      contact_ratio: 1.67          # double contact during the first 0.67 of each mesh period
      high_N_per_mm_um: 28.28      # double contact, per unit face width
      low_N_per_mm_um: 23.38       # single contact, per unit face width
damping:
  kind: stiffness_proportional     # C = beta * K_mean
  beta_s: 2.0e-6
load_N_m: {J1: 74875.84, J4: -17339.67}   # Table 1 torques, balanced (no rigid acceleration)
nominal_mesh_frequency_rad_s: 1357.59     # 216.07 Hz: wheel 136.46 rpm, pinion 589.27 rpm
operating_range_rad_s: [100.0, 1500.0]
