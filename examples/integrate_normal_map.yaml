# Integrating a normal map from a file: a 16-bit PNG in the n = 2 c - 1 coding (x right,
# y up, z toward the viewer: frame opengl), 128 x 128, of a bump with a crack (the
# surface of benchmarks/integration_table.py, written by examples/data/make_crack.py),
# integrated by least squares on the mask (poisson) and compared with the ground-truth
# depth (.npy). Paths are relative to the repository root: run it from there.
# The crack is a depth discontinuity that least squares cannot represent: it spreads the
# jump over the whole image (measured depth RMSE 5.96 px after removing the offset);
# examples/integrate_edge_preserving_crack.yaml keeps the cut (0.16 px).
version: 1
name: integrate-normal-map
output: runs/integrate-normal-map
steps:
  - use: scene.normals
    path: examples/data/crack_normals.png
    frame: opengl
  - use: integrate
    method: {use: poisson}
  - use: scene.ground_truth
    depth: examples/data/crack_depth.npy
  - use: evaluate
