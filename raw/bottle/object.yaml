# Demo object: a plastic bottle (paper scale 65 x 67 x 131 mm, about 50 g).
name: bottle
mass: 0.05
color_hints:
  object_rgb: [40, 110, 200]
  hand_rgb: [205, 155, 125]
depth_range: [0.2, 1.2]
mesh: mesh.obj
test_captures: [test_000]
