name: terr
base:
  terrain: mountains
