movemo: 1
name: fuzz
dt: 0.1
signals:
  trackPos: [0, 0.30000000000000004]
  speedX: [-1, 1]
  track: {shape: 19, range: [-1e9, 1e9]}
variables:
  r0: {type: real, init: 0, range: [-10, 10]}
  n1: {type: int, init: 0}
  n2: {type: int, init: 1, range: [-1000000, 1000000]}
clocks: [c0, c1]
functions:
  "p0": "((trackPos + speedX) == (-1))"
automata:
  A0:
    initial: l1
    locations:
      l0: {reward: "(((trackPos) ** 4) / (abs((trackPos / 0.1)) + 0.5))"}
      l1: {reward: "(exp(clamp(0, -20, 5)) / 1e-9)", invariant: "(not (trackPos < 0.30000000000000004))"}
      l2: {reward: "(min(track[4:7]) + 1e-9)"}
    edges:
      - {from: l1, to: l1, when: "(((prev(1e6) >= speedX) ? (n2 - trackPos) : (3 + track[8])) > (track[4] / (0.45 / (abs(speedX) + 0.5))))", do: ["n1 = 0", "c0 = c0 * 0.5"]}
      - {from: l1, to: l0, when: "(not ((((-n1) < trackPos) or (prev(speedX) == speedX)) and (trackPos >= 0.29999999900000004)))", do: ["n2 = (ite((speedX >= (-1/3)), 10, (-100)) - abs(0))"]}
  A1:
    initial: l0
    locations:
      l0: {reward: "cos(((sqrt(abs(trackPos)) + trackPos) / (abs((abs(3) + (speedX - speedX))) + 0.5)))"}
    edges:
      - {from: l0, to: l0, when: "p0"}
      - {from: l0, to: l0}
  A2:
    initial: l0
    locations:
      l0: {reward: "clamp(min((-2.5e1), trackPos), 0.5, 10)"}
      l1: {reward: "max(abs(max((prev(ite((speedX >= 0.999999999), track[10], track[1])) - A0.reward))), ((speedX + 1e-9) + r0))"}
    edges:
      - {from: l0, to: l0, when: "p0", do: ["r0 = clamp(abs(ite(((speedX + speedX) != 2), speedX, track[15])), -10, 10)", "r0 = ((max(0.44999999999999999999, trackPos, speedX)) ** 2)"]}
      - {from: l1, to: l0}
      - {from: l0, to: l1, do: ["c1 = 0"]}
      - {from: l0, to: l1}
      - {from: l0, to: l0, when: "(min(((speedX < 0.999999999) ? track[13] : c1), prev((track[18] / trackPos)), (c1 - trackPos)) <= ((trackPos - speedX) - (trackPos + 1e-9)))"}
      - {from: l1, to: l0, when: "(not (track[3] >= clamp(0.45, (-1), 0)))", do: ["r0 = clamp(speedX, -10, 10)", "r0 = clamp((-max(speedX, track[10], speedX)), -10, 10)"]}
      - {from: l1, to: l1, when: "(max(track[16:17]) != exp(clamp(sqrt(0.3), -20, 5)))", do: ["r0 = sqrt(abs(min(trackPos)))"]}
reward: sum
