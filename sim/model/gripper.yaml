# The paper's gripper: the shipped defaults of every linkgrip command.
# Units are in the keys (the paper's: mm, deg, Nmm, g); sim.model.params converts them to SI once.
# A file given with --params is merged over this one: it needs only the keys it changes.

finger:
  geometry:                 # Table 1 (Fig. 4b); l1 = AD, l2 = DC, l3 = CB, l4 = AB, l6 = BK
    l_ae_mm: 23.0
    l_ad_mm: 54.0
    l_ab_mm: 72.0
    l_bc_mm: 20.0
    l_cd_mm: 54.0
    l_ef_mm: 72.0           # = AB (parallelogram A-E-F-B)
    l_bf_mm: 23.0           # = AE
    l_bg_mm: 20.0
    l_bk_mm: 48.0
    l_gh_mm: 48.0           # = BK (parallelogram B-G-H-K)
    l_kh_mm: 20.0           # = BG
    l_ki_mm: 40.0
    phi_kbc_deg: 135.0
    phi_fbg_deg: 45.0
    stopper_abk_deg: 135.0  # angle ABK <= 135 deg, so theta4 >= 45 deg (the parallel mode)
    branch: 1               # four-bar assembly branch the figures show: theta2 = theta1 + BAC + CAD
    # Joint range of theta1 (ours, the paper gives none): -60 deg is Eq. 8's fully open start
    # (theta2 = 1.74 deg, proximal phalanx along +x); +23 deg is where, in parallel mode with
    # theta3 = -45 deg, the two 5 mm pads meet (width 0 at 23.48 deg).
    theta1_min_deg: -60.0
    theta1_max_deg: 23.0
    # How far the spring may twist (ours): ABK down to 45 deg, the intermediate phalanx
    # at a right angle to the proximal one. The four-bar closes over the whole range.
    theta4_max_deg: 135.0
    # End stops of the distal drive (ours): theta3 = -45 deg holds the distal phalanx along +y
    # (parallel grasp); -90 deg turns the fingertip 45 deg outward (the homing reference, away
    # from any object), +15 deg 60 deg inward (enough to hook under a ball, Fig. 17a).
    theta3_min_deg: -90.0
    theta3_max_deg: 15.0

  spring:                   # Sec. 4.1 and 5.1: tau_t = -(k_t (theta_t0 - ABK) + tau_t0)
    preload_nmm: 40.0
    stiffness_nmm_per_deg: 3.0
    rest_abk_deg: 135.0     # theta_t0

  # Link inertias: our estimate (the paper gives none). Each link is a bar of 6061 aluminium,
  # density 2700 kg/m^3, from joint to joint; couplers and the rocker 6 mm wide (in the plane)
  # x 4 mm thick, phalanges (AB, BCK, KHI) 10 mm x 6 mm. A bar of length L, width w and mass
  # m = 2700 L w t has its COM at mid-length and izz = m (L^2 + w^2) / 12 about it; a ternary link
  # is the sum of its two bars from the shared joint (parallel-axis theorem). No pins, bearings,
  # pads or motors are counted. Frames: origin at the first named joint, +x toward the second
  # (BCK: B->C, K at 135 deg; BFG: B->F, G at 45 deg; KHI: K->H, I at 90 deg).
  links:
    AD:  {mass_g: 3.499,  com_mm: [27.0, 0.0],    izz_g_mm2: 860.8}    # coupler 54 mm
    AE:  {mass_g: 1.490,  com_mm: [11.5, 0.0],    izz_g_mm2: 70.2}     # coupler 23 mm
    AB:  {mass_g: 11.664, com_mm: [36.0, 0.0],    izz_g_mm2: 5136.0}   # proximal phalanx 72 mm
    DC:  {mass_g: 3.499,  com_mm: [27.0, 0.0],    izz_g_mm2: 860.8}    # coupler 54 mm
    BCK: {mass_g: 11.016, com_mm: [-9.038, 11.979], izz_g_mm2: 4015.1} # intermediate: BC 20 + BK 48
    EF:  {mass_g: 4.666,  com_mm: [36.0, 0.0],    izz_g_mm2: 2029.5}   # coupler 72 mm
    BFG: {mass_g: 2.786,  com_mm: [9.440, 3.289], izz_g_mm2: 165.5}    # rocker: BF 23 + BG 20
    GH:  {mass_g: 3.110,  com_mm: [24.0, 0.0],    izz_g_mm2: 606.5}    # coupler 48 mm
    KHI: {mass_g: 9.720,  com_mm: [3.333, 13.333], izz_g_mm2: 2133.0}  # distal: KH 20 + KI 40

  # Gravity in the finger frame: fingers pointing down from the palm, so gravity is along +y
  # (the approach direction). Horizontal fingers: [9.81, 0] or [-9.81, 0]; pointing up: [0, -9.81].
  gravity_m_s2: [0.0, 9.81]

# Palm: the joints A of the two mirrored fingers are 60 mm apart. With 5 mm fingertip pads the
# widest opening (theta1 = -60 deg, theta4 = 45 deg, theta3 = -45 deg: fingertip I at x = 104.86 mm
# in the finger frame) is 60 + 2 (104.86 - 5) = 259.7 mm, the paper's "around 260 mm".
palm_spacing_mm: 60.0
pad_thickness_mm: 5.0
# The phalanges are 6 mm thick in the finger's plane (the link estimate's bars): an object
# touches their faces 3 mm from the link lines the paper's statics use.
phalanx_thickness_mm: 6.0
# The fingertip pad's edge is rounded to 1.5 mm (a rubber pad's moulded edge; the pads' ends
# are what slide under a coin or a card on a table). With the phalanx's 3 mm half thickness as
# the pad's end radius, a 1.75 mm coin is held only by its top corners, at ~34 deg, and squeezed
# out of the pinch: the contact-lift measured 1.3-4.4 N for 3 N with 3 mm, 3.2 N with 1.5 mm.
pad_edge_radius_mm: 1.5
