movemo: 1
name: fuzz
constants:
  K1: "1/3"
signals:
  s1: {range: [0, 40], typical: 0}
  s2: [0, 0.30000000000000004]
variables:
  n1: {type: int, init: 1}
automata:
  A7:
    initial: l1
    locations:
      l0: {reward: "abs(n1)"}
      l1: {}
  A8:
    initial: l0
    locations:
      l0: {reward: "prev(max(K1, K1))"}
      l2: {reward: "exp((ite((s2 <= 1.999999999), prev(min(s1)), cos(A7.reward)) + 1e-9))"}
