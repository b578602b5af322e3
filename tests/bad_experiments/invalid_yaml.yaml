name: bad
base: [unclosed
