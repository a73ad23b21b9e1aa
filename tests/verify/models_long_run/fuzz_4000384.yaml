movemo: 1
name: fuzz
constants:
  K0: 1
  K1: 0.1
signals:
  s0: [0, 1]
  s1: [-0.44999999999999999999, 0.45]
  v: {shape: 3, range: [0.1, 0.3]}
assume:
  - "s0 <= s0 || s0 <= 1"
clocks: [c0]
automata:
  A0:
    initial: l0
    locations:
      l0: {reward: "(((min(K1)) ** 1) + s0)"}
  A1:
    initial: l3
    locations:
      l0: {reward: "v[2]"}
      l1: {reward: "((K0 - (0 + (K0 * 2))) + abs(min(clamp((-0), 0, 10), (-10))))"}
      l2: {reward: "sin(sin(((A0.reward > (-0.34999999999999999999)) ? (A0.reward + s0) : (c0 + 1e-9))))"}
      l3: {reward: "clamp((tanh(abs(K0)) - sum(v[1:3])), 0.5, 2)"}
    edges:
      - {from: l3, to: l1, when: "(clamp(v[2], (-0.1), 0) == ((sqrt(abs(s1))) ** (-1)))"}
      - {from: l2, to: l0, when: "((s0 + s0) > 0)", do: ["c0 = c0 - 0.1"]}
      - {from: l2, to: l2, when: "(max(prev(s1), abs(s1)) != K1)", do: ["c0 = c0 - 0.1"]}
  A2:
    initial: l0
    locations:
      l0: {reward: "(clamp(cos(v[2]), 0, 0) + 1e-9)"}
      l1: {reward: "sqrt((cos((A0.reward + s1)) - (max(0, 1) + (s0 + s1))))"}
    edges:
      - {from: l1, to: l0, do: ["c0 = c0 * 0.5", "c0 = c0 - 0.1"]}
      - {from: l0, to: l1, when: "((c0 * c0) <= K1)"}
      - {from: l0, to: l1, when: "((min(c0, s1, s1) != K0) || ((K1 >= K1) or (0.3 != v[2])))", do: ["c0 = c0 * 0.5"]}
      - {from: l1, to: l1, when: "((s0 + s0) != 2)", do: ["c0 = c0 - 0.1"]}
  A3:
    initial: l0
    locations:
      l0: {reward: "((abs(((3 - 3) + c0))) ** 0)"}
      l1: {reward: "s0"}
    edges:
      - {from: l1, to: l1, when: "(0.44999999999999999999 < K0)"}
      - {from: l0, to: l1, when: "(((1 + c0) < K0) && (s1 >= prev((s1 + s0))))"}
      - {from: l0, to: l1, when: "((min(prev(((100 != K1) ? v[2] : s1))) * clamp((-0.30000000000000004), 0.3, 0.5)) == ite((s1 <= K0), max(5, 3), clamp(5, -5, 5)))"}
      - {from: l1, to: l1, when: "((s0 + s0) >= 2)", do: ["c0 = c0 - 0.1"]}
      - {from: l1, to: l1, when: "(K1 > sqrt(abs(max(c0, s0, s0))))", do: ["c0 = 0"]}
      - {from: l1, to: l0, when: "(2 >= (clamp(s1, 0.5, 10) / (-prev(((s1 == (-0.34999999999999999999)) ? s1 : s0)))))", do: ["c0 = c0 - 0.1", "c0 = c0 - 0.1"]}
reward: {weights: {A0: "1/3", A1: 0.5}}
