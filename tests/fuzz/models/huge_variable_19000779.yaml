movemo: 1
name: fuzz
dt: 0.1
signals:
  trackPos: [0, 1]
variables:
  r1: {type: real, init: 1}
clocks: [c0]
automata:
  A1:
    initial: l0
    locations:
      l0: {reward: "1"}
    edges:
      - {from: l0, to: l0, do: ["r1 = ((r1 / 1e-9) + 1e-9)"]}
