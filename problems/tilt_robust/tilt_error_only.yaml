# A perturbation spec for `jumpopt robustness --perturb` (docs/robustness.md): the tilt error
# alone (normal, sigma = 1 deg, as the default), every other perturbation switched off and the
# friction the plans assume. It isolates what planning for a range of tilts buys.
tilt_error: {sigma: 1 deg}
friction: {min: 0.7, max: 0.7}
mass: {sigma: 0}
com_offset: {sigma: 0}
delay: {max: 0}
torque_noise: {sigma: 0}
posture_error: {sigma: 0}
