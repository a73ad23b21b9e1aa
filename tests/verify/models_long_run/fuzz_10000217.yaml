movemo: 1
name: fuzz
dt: 1
constants:
  K0: 0.1
  K1: 0.1
signals:
  s0: [0, 0]
assume:
  - "(s0 <= K1)"
  - "s0 - prev(s0) <= 1"
variables:
  b0: {type: bool, init: false}
  b1: {type: bool, init: false}
  b2: {type: bool, init: true}
  r3: {type: real, init: 1e-9}
functions:
  "f0": "(((s0 / s0)) ** 4)"
automata:
  A0:
    initial: l0
    locations:
      l0: {reward: "K1"}
    edges:
      - {from: l0, to: l0, when: "(s0 == 0)", do: ["b2 = A1.l0"]}
      - {from: l0, to: l0, when: "(s0 > 0.1)", do: ["b2 = (s0 != K1)"]}
      - {from: l0, to: l0, when: "((abs(s0) * 0.5) == K1)", do: ["b2 = (clamp(s0, 2, 10) == prev(clamp(0.3, (-0.1), 1)))", "b2 = (ite((s0 == s0), s0, prev(s0)) != 0.5)"]}
      - {from: l0, to: l0, when: "(s0 != 0)", do: ["b2 = b2", "b2 = (!(s0 < K1))"]}
      - {from: l0, to: l0, when: "(min((s0 + s0), (r3 / (abs(s0) + 0.5))) <= K1)"}
      - {from: l0, to: l0, when: "A3.l1", do: ["b2 = ((K0 + f0) == 0)"]}
  A1:
    initial: l0
    locations:
      l0: {reward: "sin(((s0 / (abs(((A0.reward <= 3) ? A0.reward : s0)) + 0.5)) - abs(exp(clamp(A0.reward, -20, 5)))))"}
      l1: {reward: "clamp(s0, (-1), 0.3)"}
      l2: {}
    edges:
      - {from: l1, to: l1, when: "((s0 > 0) or b2)"}
      - {from: l1, to: l2, when: "(s0 >= K1)"}
      - {from: l1, to: l0}
      - {from: l2, to: l2, when: "(s0 > K0)"}
  A2:
    initial: l0
    locations:
      l0: {reward: "sqrt((cos((f0 + 1e-9)) + ((s0 + 1e-9) / (abs(s0) + 0.5))))"}
      l1: {reward: "(-abs(s0))"}
      l2: {}
      l3: {reward: "A1.reward"}
    edges:
      - {from: l1, to: l3, when: "(s0 <= K1)"}
      - {from: l3, to: l2, when: "((exp(clamp(f0, -20, 5)) + 1e-9) < max(ite((5 < s0), f0, s0), (prev(s0) + K1)))"}
      - {from: l3, to: l0, when: "A3.l1", do: ["b0 = (s0 <= 0)", "r3 = abs(exp(clamp(K1, -20, 5)))"]}
      - {from: l0, to: l3, when: "(s0 <= K1)"}
      - {from: l2, to: l1, when: "((clamp(3, -5, 10) == (r3 * K0)) || (exp(clamp(s0, -20, 5)) < exp(clamp(r3, -20, 5))))"}
      - {from: l3, to: l1, when: "b1", do: ["r3 = min((s0 + s0))"]}
      - {from: l2, to: l2, when: "(prev((-s0)) == r3)", do: ["b0 = ((K1 - s0) >= (-s0))", "b0 = (s0 < 0)"]}
  A3:
    initial: l0
    locations:
      l0: {reward: "s0", invariant: "(s0 < (-0.000000001))"}
      l1: {reward: ".5"}
      l2: {reward: "s0"}
      l3: {reward: "prev(exp(clamp(s0, -20, 5)))", invariant: "((s0 + r3) > (-s0))"}
    edges:
      - {from: l0, to: l2, when: "(s0 < (-0.000000001))"}
reward: {weights: {A0: 3, A1: 0, A2: -2, A3: "1/3"}}
