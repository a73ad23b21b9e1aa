movemo: 1
name: fuzz
constants:
  K0: 0.1000000000000000000001
signals:
  s0: [0.1, 0.1]
  s1: ["-1/3", "1/3"]
automata:
  A0:
    initial: l0
    locations:
      l0: {reward: "((s0 < K0) ? 0 : ((((s1) ** (-1)) + K0) - prev((K0 + s1))))"}
