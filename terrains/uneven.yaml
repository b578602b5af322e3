# Webots UnevenTerrain PROTO defaults (randomSeed 1, perlinNOctaves 3, xDimension = yDimension = 50,
# 50 m x 50 m), except where noted.
kind: uneven
height: 0.2  # not the default (size.z = 5 m): the paper's terrain amplitude
size_x: 50.0
size_y: 50.0
x_dim: 50
y_dim: 50
octaves: 3
seed: null   # null: the run seed drives the terrain (Webots default randomSeed is 1)
flat_start: 1.5  # not in the PROTO: flat pad around the start (0 = raw Webots field)
