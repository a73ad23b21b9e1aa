movemo: 1
name: fuzz
dt: "1/3"
constants:
  K0: 0.33333333333333333333
  K1: "0.1 + 1e-9"
  K2: 12345.6789
signals:
  trackPos: [0.1, 0.3]
variables:
  n0: {type: int, init: 1}
  n1: {type: int, init: 5}
  b2: {type: bool, init: false}
clocks: [c0, c1]
functions:
  "f0": "(trackPos - trackPos)"
  "p0": "(trackPos <= 0.299999999)"
automata:
  A0:
    initial: l0
    locations:
      l0: {reward: "(max(trackPos, trackPos, f0) - min(sqrt(abs(trackPos)), trackPos, (trackPos * max(prev(trackPos), trackPos, c1))))"}
    edges:
      - {from: l0, to: l0, when: "((K2 == (trackPos * trackPos)) or ((trackPos / f0) == K2))", do: ["c0 = 1", "c1 = c1 - 0.1"]}
      - {from: l0, to: l0, when: "true"}
  A1:
    initial: l0
    locations:
      l0: {reward: "((((exp(clamp(c0, -20, 5))) ** (-2))) ** 4)"}
      l1: {reward: "((-min(max(f0, trackPos), trackPos, trackPos)) + trackPos)"}
      l2: {reward: "(-trackPos)"}
    edges:
      - {from: l0, to: l2, when: "p0", do: ["c1 = c1 - 0.1"]}
      - {from: l0, to: l2, when: "b2", do: ["c0 = 0", "c0 = c0 * 0.5"]}
      - {from: l0, to: l2, when: "false", do: ["c0 = 0", "c0 = c0 - 0.1"]}
      - {from: l0, to: l2, when: "false", do: ["c1 = 0", "c0 = 1"]}
      - {from: l1, to: l1, when: "(not (A3.l0 || ((trackPos != .5) and (trackPos != 0.299999999))))"}
      - {from: l0, to: l0, when: "(trackPos != 0.1)", do: ["c1 = 0", "c1 = c1 * 0.5"]}
  A2:
    initial: l0
    locations:
      l0: {reward: "(((-10) + cos(0.33333333333333333333)) - min(ite(((trackPos != (1/6)) || (f0 != 0.1)), n0, prev(trackPos)), tanh((-2)), sqrt(((K2) ** 4))))"}
    edges:
      - {from: l0, to: l0, when: "(!false)", do: ["c0 = 0", "c1 = c1 * 0.5"]}
      - {from: l0, to: l0, when: "true"}
      - {from: l0, to: l0, when: "A0.l0", do: ["n1 = abs(ite((trackPos != 0.3), n0, 0))", "c0 = 0"]}
  A3:
    initial: l0
    locations:
      l0: {reward: "max(f0, K0)"}
    edges:
      - {from: l0, to: l0, when: "((trackPos - K0) == K0)", do: ["n0 = 2", "c1 = c1 - 0.1"]}
      - {from: l0, to: l0, when: "b2", do: ["c0 = c0 * 0.5", "c0 = 0"]}
      - {from: l0, to: l0, when: "A0.l0"}
reward: sum
