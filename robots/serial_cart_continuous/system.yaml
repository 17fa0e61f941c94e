# The serial reference machine with continuous joint1 and joint3 (nq = 6, nv = 4).
name: serial_cart_continuous
urdf: robot.urdf
gravity: [0.0, 0.0, 0.0]     # horizontal plane
plane: xy
actuated: [cart_x, joint1, joint2]        # u = (F [N], T1 [N m], T2 [N m])
passive:
  joint3: {stiffness: 50.0, damping: 0.25, rest: 0.0}   # beta: c [N m/rad], d [N m s/rad]
outputs:
  cart: {frame: cart, components: [x]}     # x_cart [m]
  tip: {frame: tip, components: [x, y]}    # (EF_x, EF_y) [m]
