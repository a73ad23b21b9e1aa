movemo: 1
name: fuzz
constants:
  K0: -7
  K1: 1e6
  K2: 1e-9
signals:
  trackPos: {range: [-1, 1], typical: -1}
  track: {shape: 19, range: [-3, 3]}
variables:
  r0: {type: real, init: -0.5}
  r1: {type: real, init: -0.5}
  n2: {type: int, init: 1, range: [-10, 10]}
  r3: {type: real, init: 0.1}
clocks: [c0, c1]
functions:
  "g0(a, b)": "min(max(trackPos, track[0]))"
automata:
  A0:
    initial: l1
    locations:
      l0: {reward: "ite(A0.l0, (prev(g0(trackPos, trackPos)) * K0), trackPos)"}
      l1: {reward: "(trackPos * n2)"}
    edges:
      - {from: l0, to: l0}
      - {from: l1, to: l0, when: "(not (((trackPos != K0) or (trackPos <= 0)) || A1.l2))", do: ["r0 = trackPos"]}
      - {from: l1, to: l1, when: "false", do: ["c0 = c0 - 0.1"]}
  A1:
    initial: l2
    locations:
      l0: {reward: "max((-ite((prev(min(trackPos)) <= trackPos), g0(trackPos, (-1e-3)), g0(trackPos, A0.reward))), (tanh(trackPos) - max((10 + K0))), (A1.l0 ? c0 : g0((c0 - trackPos), (track[0] + A0.reward))))"}
      l1: {reward: "abs((cos((2 * trackPos)) * clamp(min(0.5, track[0]), 0.5, 10)))"}
      l2: {reward: "A0.reward"}
    edges:
      - {from: l0, to: l1, when: "true", do: ["c0 = 1"]}
      - {from: l1, to: l0, when: "((ite((track[7] >= K2), trackPos, r1) <= trackPos) and ((trackPos < 0.999999999) or (trackPos > K0)))", do: ["c0 = 1"]}
      - {from: l0, to: l1, when: "((trackPos * exp(track[3])) == (-1))", do: ["c0 = 0", "c0 = c0 - 0.1"]}
reward: sum
