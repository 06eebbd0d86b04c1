# Damped pendulum theta'' = -sin(theta) - b*theta'. The angle is recast exactly with
# s = sin(theta), c = cos(theta), s^2 + c^2 = 1; the certificate speaks of the true system.
name: pendulum
state: [theta, w]
dynamics:
  - "w"
  - "-sin(theta) - b*w"
parameters:
  b: [0.8, 1.2]
angles: [theta]
