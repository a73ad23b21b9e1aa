movemo: 1
name: fuzz
dt: 0.1
constants:
  K0: "2/7"
  K1: 1e6
  K2: -2.5
signals:
  trackPos: [-1, 1]
  speedX: [0, 200]
variables:
  r0: {type: real, init: 0.1}
clocks: [c0]
functions:
  "f0": "(speedX / 2)"
automata:
  A0:
    initial: l0
    locations:
      l0: {reward: "((prev(trackPos) / 1e-9) - ((((prev((speedX + 0.5)) * 0.5) / (-4))) ** 4))"}
      l1: {reward: "abs(max(0, max(ite((trackPos <= 1), 3, 10), (5 * 2))))"}
  A1:
    initial: l0
    locations:
      l0: {reward: "(K1 / (abs((((speedX < K2) ? exp(clamp(trackPos, -20, 5)) : trackPos) + ite((trackPos != K1), speedX, abs(trackPos)))) + 0.5))"}
      l1: {reward: "max(1, (-5))"}
      l2: {reward: "(true ? sqrt(abs((A0.reward - ((-2) / 3)))) : (trackPos / (abs(f0) + 0.5)))"}
    edges:
      - {from: l0, to: l1, when: "(((r0) ** (-2)) == max(tanh(c0), (trackPos + 1e-9)))", do: ["r0 = cos(abs(r0))", "r0 = speedX"]}
      - {from: l1, to: l2, when: "((trackPos + speedX) >= 201)", do: ["r0 = f0"]}
      - {from: l2, to: l2, when: "(trackPos >= min(min(2, (-5)), 10))"}
      - {from: l2, to: l1, do: ["c0 = 1"]}
      - {from: l1, to: l0, do: ["r0 = ((3 - 2) + (speedX - speedX))", "r0 = (clamp(0.30000000000000004, 0.5, 1) / (abs(speedX) + 0.5))"]}
      - {from: l0, to: l1, when: "(speedX >= K0)"}
reward: {weights: {A0: 0.44999999999999999999, A1: "1/3"}}
