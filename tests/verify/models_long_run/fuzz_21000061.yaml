movemo: 1
name: fuzz
dt: 2
signals:
  s0: [0, 1e-6]
  s1: [0.1, 0.1]
  s2: [2, 2]
  s3: [-1, 1]
variables:
  n0: {type: int, init: 5}
  n1: {type: int, init: -1}
functions:
  "g0(a, b)": "s3"
automata:
  A0:
    initial: l2
    locations:
      l0: {reward: "(ite(((s2 == 2) or A2.l0), abs(100), 1) - (3 - (1 * max(5, 10))))"}
      l1: {}
      l2: {reward: "s2"}
      l3: {reward: "(s1 + clamp((abs(3) / 0.1), (-1), 1))"}
    edges:
      - {from: l2, to: l1, when: "(s3 != (-0.09999999999999999999))"}
      - {from: l3, to: l0, when: "(s3 != 0)"}
      - {from: l1, to: l2, when: "(s1 >= (s0 / (abs(s2) + 0.5)))"}
  A1:
    initial: l0
    locations:
      l0: {reward: "((false || A1.l0) ? (ite(A1.l2, ite((s3 <= 1), s2, 0.09999999999999999999), n1) / 3) : g0(clamp((-s2), (-0.1), 0.3), s3))"}
      l1: {reward: "s1"}
      l2: {reward: "(g0(max(ite((s2 < 2), A0.reward, s0)), max(s1, min(A0.reward, n0), clamp(A0.reward, (-1), 1))) + (n0 + s3))", invariant: "false"}
    edges:
      - {from: l2, to: l1, when: "(s0 < 0.0000005)"}
      - {from: l2, to: l2, when: "false"}
  A2:
    initial: l0
    locations:
      l0: {reward: "s2"}
    edges:
      - {from: l0, to: l0, when: "(not ((s3 + s2) != 1))", do: ["n0 = 0", "n0 = (clamp(0, -5, 10) * 5)"]}
      - {from: l0, to: l0, when: "(A3.l1 || true)"}
      - {from: l0, to: l0, when: "(s2 <= 2.1)", do: ["n0 = n1"]}
      - {from: l0, to: l0, when: "(tanh((s3 - s2)) <= 0.0000005)", do: ["n0 = 2", "n0 = 100"]}
      - {from: l0, to: l0, do: ["n0 = (-n1)"]}
      - {from: l0, to: l0, when: "true", do: ["n0 = clamp(clamp(5, -5, 5), -5, 10)"]}
      - {from: l0, to: l0, when: "(!((s0 - prev(s2)) >= s0))", do: ["n0 = 100"]}
  A3:
    initial: l0
    locations:
      l0: {reward: "clamp(exp(s3), 0.3, 2)"}
      l1: {reward: "(ite((s0 == 0.1), min(clamp(0, 0, 5), clamp(5, -5, 10)), (clamp(3, -5, 5) * 10)) - ite(((s0 + s3) <= (-1)), 1, (1 - 3)))"}
      l2: {reward: "ite((max(s2, s1) > (-1)), (ite((s0 == 0.0000005), 2, ite((s1 != 0.1), 2, 5)) - 3), ((n0 + min(n0, n0)) + 10))"}
      l3: {reward: "(ite((s3 >= 0.999999999), 1, (((-1) + 10) + abs(10))) + (g0(((s1 <= 0.099999999) ? s3 : s0), s1) - ((s0 + s1) + ((s0) ** 3))))"}
    edges:
      - {from: l0, to: l1, when: "(s1 < 0.1)", do: ["n1 = n1"]}
      - {from: l2, to: l3, when: "((((-10) + n1) > 1.999999999) || (!((s1 < s0) && ((s2 + s3) > 3))))", do: ["n1 = (((-100) * 0) * 5)"]}
      - {from: l1, to: l3, when: "((s2 * (0 + 0.1000000000000000055511151231257827)) > 0.0000005)", do: ["n1 = ((-100) * n0)"]}
      - {from: l3, to: l3, when: "((s0 != 0.0000005) and (((s0 <= 0.000000999) && (s1 > 0.1)) and (0 != s1)))", do: ["n1 = max((-100), (10 * 5))", "n1 = ite((s2 >= 2), ite((n1 == 1e-3), (-n1), 2), (5 - n1))"]}
      - {from: l0, to: l1, when: "(abs((s3 * prev(s1))) > abs(min(n1, s2, prev(min(s2)))))", do: ["n1 = 2", "n1 = 1"]}
reward: "abs((-s0))"
