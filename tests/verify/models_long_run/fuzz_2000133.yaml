movemo: 1
name: fuzz
dt: 0.1
constants:
  K0: 0.44999999999999999999
signals:
  s0: [0, 0.45]
assume:
  - "true"
clocks: [c0, c1]
functions:
  "f0": "sin(clamp(s0, 1, 2))"
automata:
  A0:
    initial: l2
    locations:
      l0: {reward: "clamp(abs(s0), 0.5, 2)"}
      l1: {reward: "3"}
      l2: {reward: "exp(clamp((max((1 * 1), abs(1)) + exp(clamp(((f0) ** (-1)), -20, 5))), -20, 5))", invariant: "(!(s0 <= 0.1))"}
  A1:
    initial: l0
    locations:
      l0: {reward: "s0"}
    edges:
      - {from: l0, to: l0, when: "(not (abs(s0) != (s0 + 1e-9)))"}
      - {from: l0, to: l0, when: "(K0 >= (5 + 3))", do: ["c0 = c0 - 0.1"]}
      - {from: l0, to: l0, when: "((((s0 != 0.30000000000000004) or (s0 == 0.1)) and (s0 == (-5))) and (c1 > K0))"}
      - {from: l0, to: l0, when: "(false or ((s0 > 3) and (s0 == 0.225)))", do: ["c0 = c0 * 0.5", "c0 = c0 * 0.5"]}
      - {from: l0, to: l0, when: "((s0 != K0) && (min((-2), 3) <= (-10)))"}
      - {from: l0, to: l0, when: "(s0 != K0)", do: ["c0 = 0"]}
      - {from: l0, to: l0, when: "(not ((s0 <= K0) and (s0 <= s0)))"}
  A2:
    initial: l1
    locations:
      l0: {reward: "c1"}
      l1: {reward: "min((0 * ((1 - 2) + (100 * 3))), 100)"}
      l2: {reward: "(clamp((sqrt(abs(c0)) + f0), 0.5, 1) + 1e-9)"}
      l3: {reward: "((c0 - clamp((prev(s0) / 2), (-1), 10)) + cos(max(((-3) + s0))))"}
    edges:
      - {from: l1, to: l3, when: "A2.l2", do: ["c1 = c1 - 0.1", "c0 = 0"]}
      - {from: l1, to: l0, when: "(abs(clamp(2, 0, 10)) == prev((s0 / (abs(s0) + 0.5))))", do: ["c0 = c0 - 0.1"]}
      - {from: l2, to: l2, when: "(s0 < K0)", do: ["c1 = c1 * 0.5", "c0 = 1"]}
      - {from: l1, to: l0, when: "(clamp((-10), -5, 10) <= (K0 / K0))"}
      - {from: l0, to: l3, do: ["c1 = 1", "c1 = c1 - 0.1"]}
reward: sum
