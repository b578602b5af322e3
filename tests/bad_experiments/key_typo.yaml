name: typo
base:
  controler: {name: proposed}
