movemo: 1
name: fuzz
signals:
  s1: [0, 0]
  s3: [0, 0.45]
automata:
  A0:
    initial: l1
    locations:
      l1: {reward: "1"}
