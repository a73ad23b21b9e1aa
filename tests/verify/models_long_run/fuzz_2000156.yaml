movemo: 1
name: fuzz
dt: "1/3"
constants:
  K0: 0.33333333333333333333
  K1: 0.44999999999999999999
  K2: 0.1
signals:
  s0: [-0.44999999999999999999, 0.45]
  s1: [0, 0]
assume:
  - "(s0 >= s1)"
variables:
  n0: {type: int, init: -1}
clocks: [c0]
functions:
  "f0": "s1"
automata:
  A0:
    initial: l0
    locations:
      l0: {}
  A1:
    initial: l0
    locations:
      l0: {reward: "(1 + (abs(100) - clamp((n0 - 0), 0, 5)))"}
      l1: {reward: "clamp(s1, 0, 2)"}
    edges:
      - {from: l0, to: l0, when: "(!true)", do: ["c0 = 0"]}
      - {from: l1, to: l0, do: ["c0 = 1"]}
      - {from: l1, to: l0, when: "(not (s1 != 0))"}
      - {from: l1, to: l1, when: "A2.l3", do: ["c0 = 0", "c0 = c0 - 0.1"]}
      - {from: l1, to: l0}
      - {from: l1, to: l0, when: "(s0 <= 0.000000000000000000005)", do: ["c0 = 1"]}
      - {from: l0, to: l1, when: "(prev(s1) < 0.000000000000000000005)", do: ["c0 = 1", "c0 = 0"]}
  A2:
    initial: l2
    locations:
      l0: {reward: "(-s0)"}
      l1: {reward: "prev((s0 / s1))", invariant: "(A2.l3 and true)"}
      l2: {reward: "A1.reward"}
      l3: {reward: "(-(n0 / 2))"}
    edges:
      - {from: l2, to: l1, when: "(clamp(1, -5, 10) != f0)", do: ["c0 = 1", "c0 = 1"]}
      - {from: l1, to: l2, when: "(s0 >= 0.449999999)"}
      - {from: l0, to: l0, when: "(s1 >= 0)", do: ["c0 = c0 * 0.5"]}
  A3:
    initial: l0
    locations:
      l0: {}
      l1: {reward: "clamp((-f0), 0.5, 10)", invariant: "((s0 / (abs(prev(s0)) + 0.5)) < abs(prev(exp(s0))))"}
    edges:
      - {from: l1, to: l1, when: "(((1e-9 / K0) / 3) <= K0)"}
      - {from: l1, to: l1, when: "((ite((prev(clamp(f0, 0, 0.3)) < 0.45), K0, n0) + (-s0)) <= (((s1 <= K0) ? f0 : s0) + 1e-9))"}
      - {from: l1, to: l1, when: "(!(prev(((K1) ** 4)) == (prev(abs(s1)) / 2)))", do: ["n0 = max(0, (100 - 2))"]}
      - {from: l0, to: l1, when: "((s1 < (-0.000000001)) && true)", do: ["n0 = ((-0) * clamp((-0), -5, 5))", "c0 = 0"]}
      - {from: l0, to: l1, when: "(s1 <= 0)", do: ["c0 = 0"]}
      - {from: l0, to: l1, when: "(s1 >= K2)", do: ["n0 = (3 - max(100, 5))", "n0 = clamp(10, 0, 10)"]}
      - {from: l0, to: l1, when: "(s0 == (-0.44999999999999999999))", do: ["n0 = (clamp(n0, -5, 10) + (-100))"]}
