# Demo object: a toy banana (paper scale 41 x 73 x 191 mm, about 28 g).
name: banana
mass: 0.028
color_hints:
  object_rgb: [230, 200, 40]
  hand_rgb: [205, 155, 125]
depth_range: [0.2, 1.2]
mesh: mesh.obj
test_captures: [test_000]
