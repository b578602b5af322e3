# Flat ground: one infinite plane at z = 0.
kind: flat
