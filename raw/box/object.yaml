# Demo object: a small cardboard box (paper scale 39 x 61 x 106 mm, 21 g).
# Its captures and mesh.obj are made by the pipeline (rules demo_mesh and synth).
name: box
mass: 0.021
color_hints:
  object_rgb: [200, 60, 45]
  hand_rgb: [205, 155, 125]
depth_range: [0.2, 1.2]
mesh: mesh.obj
test_captures: [test_000]
