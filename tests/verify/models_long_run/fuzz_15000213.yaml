movemo: 1
name: fuzz
dt: 0.1
constants:
  K0: -2.5
  K1: 0.45
  K2: -0.000001
signals:
  s0: {range: [0, 200], typical: 200}
  s1: [0, 0.30000000000000004]
  s2: [0, 0.30000000000000004]
assume:
  - "((not (s2 != 0.15000000000000002)) and (s0 != 0.1))"
variables:
  b0: {type: bool, init: true}
  n1: {type: int, init: -1, range: [-1000000, 1000000]}
  r2: {type: real, init: 1}
  r3: {type: real, init: 1}
clocks: [c0]
functions:
  "f0": "s1"
  "g0(a, b)": "((s1 - s1) + (s0 / 1e-9))"
automata:
  A0:
    initial: l1
    locations:
      l0: {reward: "1"}
      l1: {reward: "ite((s1 < (7500000000000001/75000000000000000)), ite((s2 == 0.29999999900000004), ite((f0 >= 0), 10, ((-5) - 1)), (3 + (2 + 0))), 3)"}
    edges:
      - {from: l0, to: l0}
      - {from: l0, to: l0, when: "(K1 < (7500000000000001/75000000000000000))", do: ["r2 = exp(clamp((s0 + r2), -20, 5))", "c0 = c0 * 0.5"]}
      - {from: l0, to: l1, when: "A4.l0"}
      - {from: l0, to: l1, when: "(cos(s1) != prev((s2 + s2)))"}
  A1:
    initial: l2
    locations:
      l0: {reward: "prev(max(s0))", invariant: "(s2 > 0.29999999900000004)"}
      l1: {reward: "1"}
      l2: {reward: "s1"}
      l3: {reward: "prev(K0)"}
    edges:
      - {from: l0, to: l1, when: "(s0 <= 100)", do: ["c0 = c0 * 0.5", "c0 = c0 * 0.5"]}
      - {from: l1, to: l3, when: "b0", do: ["c0 = 0"]}
      - {from: l1, to: l0, when: "(s1 <= 0.15000000000000002)", do: ["c0 = 1", "c0 = c0 * 0.5"]}
      - {from: l3, to: l3, when: "((0.09999999999999999999 + ((-3) + s0)) < 0.30000000000000004)"}
      - {from: l1, to: l2, when: "(s2 >= 0.30000000000000004)", do: ["c0 = 0"]}
      - {from: l3, to: l3, do: ["c0 = 1"]}
  A2:
    initial: l0
    locations:
      l0: {reward: "((s0 == 199.999999999) ? (A1.l0 ? 0.1000000000000000055511151231257827 : prev((s1 - K2))) : (exp((n1 + prev((s1 / (abs(K2) + 0.5))))) - ((A0.reward / (abs(2.5e1) + 0.5)) + exp((-0.45)))))"}
    edges:
      - {from: l0, to: l0, when: "((s1 >= 0) or true)", do: ["c0 = c0 - 0.1"]}
      - {from: l0, to: l0, do: ["c0 = 1"]}
      - {from: l0, to: l0, do: ["c0 = c0 - 0.1"]}
      - {from: l0, to: l0, when: "((prev(s2) > K1) && ((s1 + s2) >= 0))", do: ["c0 = 0", "c0 = c0 - 0.1"]}
      - {from: l0, to: l0, when: "A4.l0"}
      - {from: l0, to: l0, when: "(ite(A6.l0, abs(7.), sqrt(abs(s1))) > (7500000000000001/75000000000000000))"}
  A3:
    initial: l0
    locations:
      l0: {reward: "exp(clamp(ite((K1 != abs(prev(exp(K1)))), s0, K2), -20, 5))"}
      l1: {}
      l2: {reward: "(max(s0, s2, g0(c0, f0)) + 1e-9)"}
    edges:
      - {from: l0, to: l0}
      - {from: l0, to: l2, when: "(g0(r2, max(s2)) == 2.5e1)", do: ["b0 = (false or (s1 >= s0))", "b0 = (s2 >= (f0 * s2))"]}
      - {from: l2, to: l0, when: "(f0 >= c0)"}
      - {from: l1, to: l1, when: "(s2 > 0.29999999900000004)"}
  A4:
    initial: l0
    locations:
      l0: {}
      l1: {reward: "f0"}
      l2: {reward: "f0"}
    edges:
      - {from: l2, to: l2, when: "(s1 >= 0.29999999900000004)"}
      - {from: l1, to: l1, when: "(max(prev(s1)) > clamp((3 / (abs(s1) + 0.5)), 0, 10))", do: ["c0 = 1"]}
      - {from: l1, to: l2, when: "(s2 > 0.1)"}
      - {from: l0, to: l0, when: "(true || (exp(clamp(s1, -20, 5)) == abs(f0)))"}
      - {from: l1, to: l0, when: "((s0 > 199.999999999) and ((s0 == 0.1) || (s1 != 0.29999999900000004)))", do: ["c0 = c0 - 0.1"]}
      - {from: l0, to: l0, when: "true"}
  A5:
    initial: l3
    locations:
      l0: {reward: "1"}
      l1: {reward: "prev((-s1))"}
      l2: {reward: "((clamp((3 - 100), 0, 10) - (ite((s0 <= s0), 3, (-1)) - (0 * 5))) - clamp((ite((s0 > 199.999999999), 3, (-3)) * 0), -5, 5))"}
      l3: {reward: "(min(ite(true, clamp(1, -5, 5), min(100, 1)), 5) - (abs(abs(2)) - (-2)))"}
    edges:
      - {from: l0, to: l2, when: "false", do: ["c0 = 1"]}
      - {from: l1, to: l1, when: "A1.l3", do: ["c0 = c0 * 0.5", "c0 = c0 * 0.5"]}
      - {from: l2, to: l0, when: "(s1 != K2)", do: ["c0 = 1", "c0 = 1"]}
      - {from: l0, to: l2, when: "A5.l1"}
      - {from: l2, to: l0, when: "((min(0.45, s0, prev(g0(s2, f0))) <= s0) && (s2 == 0.15000000000000002))", do: ["c0 = 1", "c0 = 0"]}
  A6:
    initial: l1
    locations:
      l0: {reward: "s2"}
      l1: {reward: "A0.reward", invariant: "((prev(2.5e1) <= prev(((K0) ** 2))) && A6.l0)"}
      l2: {reward: "s1"}
      l3: {reward: "1"}
    edges:
      - {from: l2, to: l0, do: ["c0 = 0", "c0 = c0 * 0.5"]}
      - {from: l1, to: l1, when: "b0"}
      - {from: l2, to: l2, do: ["c0 = 0"]}
      - {from: l2, to: l3, when: "((((s2 == 2) || (s2 != 0)) || (s0 != 199.999999999)) and b0)", do: ["c0 = c0 - 0.1"]}
      - {from: l3, to: l3, when: "A6.l0"}
  A7:
    initial: l1
    locations:
      l0: {reward: "(-s2)"}
      l1: {reward: "(s1 - 1e6)"}
      l2: {reward: "5"}
    edges:
      - {from: l1, to: l1, when: "false", do: ["c0 = 1"]}
      - {from: l0, to: l2, when: "b0"}
      - {from: l1, to: l2, when: "b0", do: ["c0 = 1"]}
      - {from: l2, to: l2, when: "b0", do: ["c0 = c0 * 0.5"]}
      - {from: l2, to: l0, when: "(true && (s0 <= (s1 + 1e-9)))", do: ["c0 = c0 * 0.5"]}
      - {from: l1, to: l1, when: "true", do: ["c0 = 0", "c0 = c0 * 0.5"]}
      - {from: l1, to: l0, when: "(((s1 + s1) == 0.60000000000000008) || (s2 >= 0.29999999900000004))", do: ["c0 = 1"]}
  A8:
    initial: l1
    locations:
      l0: {reward: "sin((s0 * sqrt(abs(s2))))"}
      l1: {reward: "(sqrt((sqrt(f0) * (-s1))) / (abs((ite(((s0 + s2) == 200.30000000000000004), (s1 * A6.reward), sqrt(prev(s2))) - (s2 / 0.1))) + 0.5))"}
    edges:
      - {from: l1, to: l1, when: "((s2 + s2) > 0.60000000000000008)", do: ["c0 = 0"]}
      - {from: l0, to: l0, when: "false"}
      - {from: l1, to: l1, when: "(s1 <= K2)", do: ["c0 = 1", "c0 = c0 - 0.1"]}
      - {from: l1, to: l1, when: "(s1 >= K2)", do: ["c0 = c0 - 0.1"]}
      - {from: l1, to: l1, when: "b0", do: ["c0 = c0 * 0.5"]}
reward: sum
