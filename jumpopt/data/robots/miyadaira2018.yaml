# The 3-DOF leg of Miyadaira et al. (2018), Table I. SI units (m, kg, kg·m², rad, N·m).
#
# Frame S0 sits at the toe tip; x is vertical (up), y horizontal; gravity is −g·e_x.
# A link with absolute angle a points along (x, y) = (cos a, sin a); `com` is the distance of the
# link's centre of mass from its proximal joint along the link; `inertia` is I_z about the link's CoM.
#
# The joint limits are NOT in the paper: they are jumpopt's assumption for a small servo-driven leg,
# generous enough that the paper's jumps (peaks ~0.6/1.7/0.8 N·m, ~9 rad/s) are inside them.
name: miyadaira2018
source: "Miyadaira et al., IEEE Latin America Transactions 16(1), 2018, Table I"
gravity: 9.81
foot:
  length: 0.134           # l_foot: toe to heel along the sole
  sole:                   # link 1: toe -> under the ankle, at theta1 = -phi - pi/2 (docs/model.md)
    length: 0.084
    com: 0.068
    mass: 0.105
    inertia: 1.45e-4
  upright:                # link 2: -> the ankle, at theta2 = pi/2 relative to the sole
    length: 0.021
    com: 0.019
    mass: 0.017
    inertia: 1.54e-6
links:                    # actuated links, proximal to distal; `joint` names the joint at their base
  - name: shank
    joint: ankle          # theta3
    length: 0.200
    com: 0.092
    mass: 0.240
    inertia: 8.02e-4
    limits: {position: ["-60 deg", "90 deg"], velocity: 20.0, torque: 2.5}
  - name: thigh
    joint: knee           # theta4
    length: 0.200
    com: 0.094
    mass: 0.363
    inertia: 8.35e-4
    limits: {position: ["-150 deg", "0 deg"], velocity: 20.0, torque: 2.5}
  - name: trunk
    joint: hip            # theta5
    length: 0.200
    com: 0.114
    mass: 0.627
    inertia: 1.30e-3
    limits: {position: ["0 deg", "150 deg"], velocity: 20.0, torque: 2.5}
