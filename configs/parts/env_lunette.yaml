# The realistic rig (envs/lunette.py) with the full image pipeline at the seed's resolution.
env:
  preset: lunette
  resolution: 1920
  sensing: image
