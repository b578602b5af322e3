name: wrong-type
base:
  duration: twenty
