# Edge-preserving integration of a surface with a step: the normal map of
# examples/integrate_normal_map.yaml (a bump with a crack whose jump grows from 0 at its
# tip to 38 px at the border). The Durou-Aujol-Courteille weights 1 / (1 + a |p_y - q_x|)
# cut the edges where the field is not integrable, and one sparse solve keeps the step
# (measured depth RMSE 0.16 px against 5.96 px for poisson). Paths are relative to the
# repository root: run it from there.
version: 1
name: integrate-edge-preserving-crack
output: runs/integrate-edge-preserving-crack
steps:
  - use: scene.normals
    path: examples/data/crack_normals.png
  - use: integrate
    method: {use: edge_preserving, a: 10000.0}
  - use: scene.ground_truth
    depth: examples/data/crack_depth.npy
  - use: evaluate
