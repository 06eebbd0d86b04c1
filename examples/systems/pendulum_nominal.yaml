# Damped pendulum with b = 1 and a hand-written energy-like Lyapunov function.
name: pendulum_nominal
state: [theta, w]
dynamics:
  - "w"
  - "-sin(theta) - w"
lyapunov: "3*(1 - cos(theta)) + sin(theta)*w + w^2"
angles: [theta]
