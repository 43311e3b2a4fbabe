# Level-set segmentation of the synthetic rhombus of Tozza's talk, expansion case.
# A square of side 1.5 turned by 45 degrees (area 2.25) in [-2, 2]^2, no noise; the
# front starts as a circle of radius 0.25 at the centre and expands with -c~,
# c = 1 / (1 + |grad I|^2) (mu = 2, no pre-smoothing), until the band of radius
# max(dx, dy) around it moves slower than tol = 0.1 per unit time (E_inf / dt).
version: 1
name: segment-rhombus
output: runs/segment-rhombus
steps:
  - use: scene.shapes
    shape: [202, 202]
    x: [-2.0, 2.0]
    y: [-2.0, 2.0]
    shapes:
      - {type: rhombus, center: [0.0, 0.0], half_diagonals: [1.0606601717798212, 1.0606601717798212]}
  - use: segment
    direction: expand
    velocity: c1
    mu: 2.0
    sigma: 0.0
    extended: true
    front:
      - {type: circle, center: [0.0, 0.0], radius: 0.25}
    stopping: E_inf
    tol: 0.1                          # per unit time: |v_t| on the front
    cfl: 0.5
    scheme: {use: llf}
    sparse_field: false               # the full grid: the solver of the published table
