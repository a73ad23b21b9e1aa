movemo: 1
name: fuzz
dt: 0.1
constants:
  K0: 0.45
  K1: -0.000001
  K2: -7
signals:
  s0: {range: [0, 200], typical: 200}
assume:
  - "(true or (s0 < 100))"
  - "(!(s0 != 199.999999999))"
variables:
  r0: {type: real, init: 0.1, range: [-10, 10]}
clocks: [c0, c1]
automata:
  A0:
    initial: l3
    locations:
      l0: {reward: "s0"}
      l1: {reward: "(exp(clamp(clamp(K2, 0, 0.5), -20, 5)) / (abs(s0) + 0.5))"}
      l2: {reward: "sqrt(abs(K2))"}
      l3: {reward: "max(sqrt(abs(s0)), ((s0 <= K0) ? ite((s0 > s0), (s0 / (abs(s0) + 0.5)), K1) : exp(s0)), exp(clamp(exp(clamp((c0 / (abs(r0) + 0.5)), -20, 5)), -20, 5)))"}
    edges:
      - {from: l3, to: l0, do: ["c0 = c0 * 0.5", "c1 = c1 - 0.1"]}
      - {from: l3, to: l1, when: "(s0 <= (max((-10), (-2)) * clamp(100, -5, 10)))", do: ["c0 = 0", "c1 = c1 * 0.5"]}
  A1:
    initial: l1
    locations:
      l0: {reward: "exp(clamp(((min(0, 3) + (-K2)) + (((s0 == K1) ? s0 : s0) - prev(s0))), -20, 5))"}
      l1: {reward: "(tanh(ite((2.5e1 >= s0), (s0 / (abs(A0.reward) + 0.5)), max(prev(((s0 < (200/3)) ? s0 : (-123.456))), prev((s0 / s0))))) + 1e-9)"}
    edges:
      - {from: l1, to: l1, when: "(s0 >= 100)", do: ["c0 = c0 - 0.1"]}
      - {from: l1, to: l1, when: "(s0 >= (200/3))", do: ["c0 = 1"]}
      - {from: l1, to: l1, when: "((s0 / (abs(s0) + 0.5)) > min(ite((s0 == s0), s0, s0), s0, prev(s0)))", do: ["c0 = 1"]}
  A2:
    initial: l2
    locations:
      l0: {reward: "K0"}
      l1: {reward: "K2", invariant: "((!(prev(clamp(s0, (-0.1), 10)) >= K1)) or (s0 <= 0.1))"}
      l2: {reward: "clamp(ite(((-0.2) <= K2), abs(3), 0), 0, 10)"}
