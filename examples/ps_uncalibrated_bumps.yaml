# Uncalibrated photometric stereo: the lights are not given to the solver. The bumps at
# 64 x 64 under 8 distant lights 30 degrees off the optical axis (Lambert, uniform albedo
# 0.8, noise 0.005, seed 2). The method factors the image matrix at rank 3 (Hayakawa),
# enforces integrability down to the generalized bas-relief group and picks the GBR of
# minimal albedo variance (prior: variance; entropy and tv are the alternatives); the
# convex/concave flip by `orientation: convex`. evaluate reports the angular error, the
# estimated lights' errors and the residual GBR (mu, nu, lambda; 0, 0, 1 is exact).
# Measured: mean / median angular error 0.428 / 0.400 degrees (calibrated least squares
# on the same images, method {use: least_squares}: 0.422 / 0.394), lights 0.072 degrees
# off on average, residual GBR (0.0003, -0.0012, 0.9999).
version: 1
name: ps-uncalibrated-bumps
output: runs/ps-uncalibrated-bumps
seed: 2
steps:
  - use: scene.synthetic
    surface: bumps
    shape: [64, 64]
    reflectance: {use: lambert, albedo: 0.8}
    noise: 0.005
    lights:
      use: directional
      directions:   # a ring at 30 degrees from the axis, azimuths 0.3 + k 45 degrees
        - [0.4777, 0.1478, 0.8660]
        - [0.2333, 0.4422, 0.8660]
        - [-0.1478, 0.4777, 0.8660]
        - [-0.4422, 0.2333, 0.8660]
        - [-0.4777, -0.1478, 0.8660]
        - [-0.2333, -0.4422, 0.8660]
        - [0.1478, -0.4777, 0.8660]
        - [0.4422, -0.2333, 0.8660]
  - use: photometric_stereo
    method: {use: uncalibrated, prior: variance}
  - use: integrate
    method: {use: poisson}
  - use: evaluate
