movemo: 1
name: fuzz
dt: "1/3"
signals:
  trackPos: [-1, 1]
  speedX: [-5, -1]
  angle: [-3.14, 3.14]
  damage: [0, 10000]
assume:
  - "(tanh(speedX) < (-4.9))"
  - "(damage < 1)"
variables:
  r0: {type: real, init: 1e-9}
clocks: [c0, c1]
functions:
  "g0(a, b)": "a"
automata:
  A0:
    initial: l1
    locations:
      l0: {}
      l1: {reward: "(trackPos / (abs((speedX + (exp(clamp(speedX, -20, 5)) / 3))) + 0.5))"}
      l2: {reward: "exp(clamp(damage, -20, 5))"}
reward: sum
