# Flat ground: a heightfield of zero amplitude on the uneven terrain's grid (50 m x 50 m, 50 x 50
# points), so flat and uneven ground use the same contact model (MuJoCo's hfield collider).
kind: flat
