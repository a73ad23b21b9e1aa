movemo: 1
name: fuzz
dt: 0.2
constants:
  K0: 12345.6789
  K1: 0.44999999999999999999
signals:
  s0: [0, 200]
  s1: [0, 0.45]
  v: {shape: 3, range: [0, 0.45]}
assume:
  - "s0 - prev(s0) <= 101"
  - "true"
variables:
  b0: {type: bool, init: false}
  n1: {type: int, init: -1}
clocks: [c0]
functions:
  "g0(a, b)": "max((v[0] + 10))"
automata:
  A0:
    initial: l1
    locations:
      l0: {reward: "exp(clamp(n1, -20, 5))"}
      l1: {reward: "max(max(s1, (tanh(s1) * (0.45 + v[1])), max(abs(s1), sin(s0), n1)), (min(clamp(v[2], (-1), 0.3)) + sqrt(abs(((K1) ** (-1))))), abs(((n1 - c0) - (s1 + 1e-9))))", invariant: "(K1 != 0.1)"}
      l2: {reward: "s1"}
      l3: {reward: "s1"}
    edges:
      - {from: l3, to: l1, when: "A0.l3"}
      - {from: l2, to: l1, when: "b0", do: ["c0 = c0 - 0.1", "n1 = abs(100)"]}
  A1:
    initial: l1
    locations:
      l0: {reward: "ite(A0.l0, min(ite((prev(sqrt(s0)) > 0.1), 5, abs(2)), 1), (ite(false, n1, max(100, 2)) - ((0 - 0) + ite((c0 == (200/3)), n1, 2))))"}
      l1: {reward: "clamp(abs(A0.reward), (-0.1), 2)"}
      l2: {reward: "((s1) ** 4)"}
    edges:
      - {from: l2, to: l0, when: "(s1 > 0.45)"}
      - {from: l2, to: l2, when: "(s0 <= 200)"}
      - {from: l2, to: l1, when: "(s0 == s1)"}
      - {from: l0, to: l1, when: "(min(max(prev(s1), s1, v[2]), sqrt(abs(s1)), s1) == 100)", do: ["b0 = (not (v[1] == s1))"]}
      - {from: l1, to: l2, when: "b0"}
      - {from: l0, to: l2, when: "(s1 <= K0)", do: ["c0 = c0 * 0.5"]}
reward: sum
